"""MAVLink 2 frames as one vehicle (or ground station) sends them, parsed back by pymavlink."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

FIXED_WING, GCS = mavlink2.MAV_TYPE_FIXED_WING, mavlink2.MAV_TYPE_GCS
ARDUPILOT, INVALID = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink2.MAV_AUTOPILOT_INVALID


class Sender:
    """Encodes messages as one (sysid, compid) would and parses them back as received."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.rx = mavlink2.MAVLink(None)

    def __call__(self, msg):
        (parsed,) = self.rx.parse_buffer(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return parsed


def heartbeat(mav_type: int, autopilot: int):
    return mavlink2.MAVLink_heartbeat_message(mav_type, autopilot, 0, 0, 4, 3)


def flight(send: Sender, t0_ms: int, n: int):
    """``n`` attitude samples at 10 Hz, each with the velocity message of its cycle."""
    for k in range(n):
        t_ms = t0_ms + 100 * k
        yield t_ms, send(mavlink2.MAVLink_attitude_message(t_ms, 0.1, 0.05, 1.0, 0, 0, 0))
        yield (
            t_ms,
            send(
                mavlink2.MAVLink_global_position_int_message(
                    t_ms, 473_977_420, 85_455_940, 600_000, 100_000, 2000, 0, 0, 9000
                )
            ),
        )
