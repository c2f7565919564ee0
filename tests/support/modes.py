"""A plane's tlog whose HEARTBEATs (1 Hz) carry its flight mode on a plan, climbing and flying
north at 10 Hz, armed after 10 s, with the firmware's version in a STATUSTEXT."""

from __future__ import annotations

import struct
from collections.abc import Callable
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav2

#: The log's first message time [us since the Unix epoch].
MODE_LOG_T0_US = 1_700_000_000_000_000
PLANE_MODES = {v: k for k, v in mavutil.mode_mapping_apm.items()}  # name -> custom_mode


def mode_log(path: Path, plan: Callable[[float], str], n: int = 600) -> Path:
    """A plane flying at 10 Hz for n/10 s; its HEARTBEAT (1 Hz) in mode ``plan(t_s)``."""
    link = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    out = bytearray()
    for i in range(n):
        t_us = MODE_LOG_T0_US + i * 100_000
        msgs = [mav2.MAVLink_attitude_message(i * 100, 0.0, 0.05, 1.0, 0, 0, 0)]
        msgs.append(mav2.MAVLink_global_position_int_message(
            i * 100, 473_977_000 + 50 * i, 85_455_000, 500_000 + 40 * i, 40 * i, 2000, 0, -40, 9000
        ))  # fmt: skip
        if i % 10 == 0:
            armed = mav2.MAV_MODE_FLAG_SAFETY_ARMED if i >= 100 else 0
            msgs.append(mav2.MAVLink_heartbeat_message(
                mav2.MAV_TYPE_FIXED_WING, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | armed, PLANE_MODES[plan(i / 10)], 4, 3,
            ))  # fmt: skip
        if i == 3:
            msgs.append(mav2.MAVLink_statustext_message(6, b"ArduPlane V4.5.7 (1b2c3d4e)"))
        for m in msgs:
            out += struct.pack(">Q", t_us) + m.pack(link)
    path.write_bytes(bytes(out))
    return path


def three_modes(t_s: float) -> str:
    """MANUAL, then AUTO from 20 s, then RTL from 45 s."""
    return "MANUAL" if t_s < 20 else ("AUTO" if t_s < 45 else "RTL")
