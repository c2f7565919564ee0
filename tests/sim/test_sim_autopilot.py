"""How the simulated autopilot schedules messages and answers a GCS (no link involved)."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavframes.sim import STREAM_GROUPS, Autopilot, SimConfig
from mavframes.sim.autopilot import due_times_ms

GCS = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)


def _decoded(msg):
    """The message as a GCS would send it: packed and parsed back by pymavlink."""
    return mavlink2.MAVLink(None).decode(bytearray(msg.pack(GCS)))


@pytest.mark.parametrize("hz", [1.0, 3.0, 4.0, 10.0, 7.3, 50.0])
def test_due_times_do_not_depend_on_how_the_window_is_cut(hz):
    whole = due_times_ms(hz, 7, 0, 10_000)
    cuts = [0, 1, 333, 1000, 1001, 4567, 9999, 10_000]
    pieces = zip(cuts[:-1], cuts[1:], strict=True)
    parts = np.concatenate([due_times_ms(hz, 7, a, b) for a, b in pieces])
    assert parts.tolist() == whole.tolist()
    assert len(whole) == pytest.approx(10.0 * hz, abs=1)
    assert np.all(np.diff(whole) >= int(1000 / hz))
    assert due_times_ms(0.0, 0, 0, 1000).size == 0


def test_messages_of_a_burst_come_out_in_a_fixed_order():
    ap = Autopilot(SimConfig(), extra_streams=True)
    t, msgs = ap.messages(0, 1000)
    assert np.all(np.diff(t) >= 0)
    first = [m.get_type() for m in msgs[:6]]
    assert first == ["HEARTBEAT", "ATTITUDE", "AHRS2", "AOA_SSA", "VFR_HUD", "GLOBAL_POSITION_INT"]
    assert ap.sent == {}  # nothing is sent until packed


def test_request_data_stream_sets_a_group_and_all():
    ap = Autopilot(SimConfig(), extra_streams=True)
    req = mavlink2.MAVLink_request_data_stream_message(1, 1, mavlink2.MAV_DATA_STREAM_EXTRA1, 25, 1)
    assert ap.handle(_decoded(req), 1000) == []
    for name in STREAM_GROUPS[mavlink2.MAV_DATA_STREAM_EXTRA1]:
        assert ap.rates[name] == 25.0
    assert ap.rates["VFR_HUD"] == 10.0
    stop_all = mavlink2.MAVLink_request_data_stream_message(
        1, 1, mavlink2.MAV_DATA_STREAM_ALL, 0, 0
    )
    ap.handle(_decoded(stop_all), 2000)
    streamed = [n for names in STREAM_GROUPS.values() for n in names]
    assert all(ap.rates[n] == 0 for n in streamed)
    assert ap.rates["HEARTBEAT"] == 1.0
    t, msgs = ap.messages(3000, 6000)
    assert {m.get_type() for m in msgs} == {"HEARTBEAT"}
    # a request for another vehicle is ignored
    other = mavlink2.MAVLink_request_data_stream_message(7, 1, mavlink2.MAV_DATA_STREAM_ALL, 4, 1)
    ap.handle(_decoded(other), 7000)
    assert ap.rates["ATTITUDE"] == 0.0


def test_set_message_interval_is_acknowledged():
    ap = Autopilot(SimConfig(), extra_streams=False)

    def command(msg_id, interval_us, command=mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL):
        cmd = mavlink2.MAVLink_command_long_message(
            1, 1, command, 0, msg_id, interval_us, 0, 0, 0, 0, 0
        )
        (ack,) = ap.handle(_decoded(cmd), 5000)
        assert (ack.command, ack.target_system, ack.target_component) == (command, 255, 190)
        return ack.result

    assert command(mavlink2.MAVLINK_MSG_ID_ATTITUDE, 40_000) == mavlink2.MAV_RESULT_ACCEPTED
    assert ap.rates["ATTITUDE"] == 25.0
    t, msgs = ap.messages(5001, 7001)
    assert sum(m.get_type() == "ATTITUDE" for m in msgs) == 50
    assert command(mavlink2.MAVLINK_MSG_ID_ATTITUDE, -1) == mavlink2.MAV_RESULT_ACCEPTED
    assert ap.rates["ATTITUDE"] == 0.0
    assert command(mavlink2.MAVLINK_MSG_ID_ATTITUDE, 0) == mavlink2.MAV_RESULT_ACCEPTED
    assert ap.rates["ATTITUDE"] == 10.0
    assert command(mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 100_000) == 0
    assert ap.rates["ATTITUDE_QUATERNION"] == 10.0
    assert command(mavlink2.MAVLINK_MSG_ID_SIMSTATE, 100_000) == mavlink2.MAV_RESULT_FAILED
    assert command(0, 0, command=mavlink2.MAV_CMD_COMPONENT_ARM_DISARM) == (
        mavlink2.MAV_RESULT_UNSUPPORTED
    )


def test_gcs_heartbeats_are_noted_and_vehicle_heartbeats_are_not():
    ap = Autopilot(SimConfig())
    gcs = mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_GCS, 8, 0, 0, 0, 3)
    plane = mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_FIXED_WING, 3, 0, 0, 0, 3)
    ap.handle(_decoded(gcs), 0)
    ap.handle(_decoded(plane), 0)
    assert ap.gcs_heartbeats == 1 and ap.gcs_sysid == 255
