"""The live monitor's idea of who is a vehicle, fed real MAVLink 2 frames parsed by pymavlink."""

from __future__ import annotations

import dataclasses

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavframes.config import Config
from mavframes.ingest.inputs import INPUTS, Candidate
from mavframes.live.monitor import COVERING, LiveMonitor, covering
from mavframes.pipeline import enum_names

from support.vehicle_frames import ARDUPILOT, FIXED_WING, GCS, INVALID, Sender, flight, heartbeat


def rows_of(out) -> int:
    return sum(len(d) for d in out)


def monitor() -> LiveMonitor:
    config = Config()
    return LiveMonitor(config, config.derive, enum_names("ardupilotmega"))


def test_a_ground_station_heartbeat_on_a_vehicles_id_does_not_wipe_the_vehicle():
    mon, plane = monitor(), Sender(1, 1)
    t_unix0 = 1.7e9
    rows = rows_of(mon.feed(t_unix0, plane(heartbeat(FIXED_WING, ARDUPILOT))))
    for t_ms, msg in flight(plane, 1000, 20):
        rows += rows_of(mon.feed(t_unix0 + t_ms / 1000.0, msg))
    # a forged (or misconfigured) GCS heartbeat carrying the vehicle's own (sysid, compid)
    rows += rows_of(mon.feed(t_unix0 + 3.05, plane(heartbeat(GCS, INVALID))))
    for t_ms, msg in flight(plane, 3100, 20):
        rows += rows_of(mon.feed(t_unix0 + t_ms / 1000.0, msg))
    rows += rows_of(mon.flush())
    assert rows == 40  # every attitude sample of the vehicle, before and after the claim
    assert list(mon.vehicles) == [(1, 1)]
    assert mon.ignored_messages == 1  # the claim itself, counted


def test_a_ground_station_that_turns_out_to_be_a_vehicle_becomes_one():
    mon, sender = monitor(), Sender(7, 1)
    t_unix0 = 1.7e9
    mon.feed(t_unix0, sender(heartbeat(GCS, INVALID)))
    rows = 0
    for t_ms, msg in flight(sender, 1000, 5):  # a ground station's traffic: not a vehicle's
        rows += rows_of(mon.feed(t_unix0 + t_ms / 1000.0, msg))
    assert rows_of(mon.flush()) == 0 and not mon.vehicles
    mon.feed(t_unix0 + 2.0, sender(heartbeat(FIXED_WING, ARDUPILOT)))
    for t_ms, msg in flight(sender, 2100, 5):
        rows += rows_of(mon.feed(t_unix0 + t_ms / 1000.0, msg))
    rows += rows_of(mon.flush())
    assert rows == 5 and list(mon.vehicles) == [(7, 1)]


def test_a_sender_of_attitude_is_a_vehicle_until_its_heartbeat_names_it():
    """As replay: a sender of ATTITUDE is a vehicle of unknown type, named by its HEARTBEAT."""
    mon, plane = monitor(), Sender(3, 1)
    t_unix0 = 1.7e9
    before = []
    for t_ms, msg in flight(plane, 1000, 10):
        before += mon.feed(t_unix0 + t_ms / 1000.0, msg)
    mon.feed(t_unix0 + 2.0, plane(heartbeat(FIXED_WING, ARDUPILOT)))
    after = []
    for t_ms, msg in flight(plane, 2100, 10):
        after += mon.feed(t_unix0 + t_ms / 1000.0, msg)
    after += mon.flush()
    assert rows_of(before) + rows_of(after) == 20 and mon.ignored_messages == 0
    assert {(d.vehicle.sysid, d.vehicle.type_name) for d in before} == {(3, "UNKNOWN")}
    assert {(d.vehicle.sysid, d.vehicle.type_name) for d in after} == {(3, "FIXED_WING")}


def test_senders_of_attitude_take_at_most_max_vehicles_places():
    config = Config()
    mon = LiveMonitor(config, config.derive, enum_names("ardupilotmega"), max_vehicles=2)
    t_unix0, rows = 1.7e9, 0
    for sysid in range(1, 6):
        for t_ms, msg in flight(Sender(sysid, 1), 1000, 3):
            rows += rows_of(mon.feed(t_unix0 + t_ms / 1000.0, msg))
    rows += rows_of(mon.flush())
    assert sorted(mon.vehicles) == [(1, 1), (2, 1)] and rows == 6
    assert mon.refused_vehicles == {(3, 1), (4, 1), (5, 1)}
    assert mon.ignored_messages == 3 * 6  # every attitude and position of the refused three


def test_a_vehicle_keeps_its_place_while_it_sends_attitude_and_frees_it_when_silent():
    config = Config()
    mon = LiveMonitor(config, config.derive, enum_names("ardupilotmega"), max_vehicles=1)
    plane, other, t_unix0 = Sender(1, 1), Sender(2, 1), 1.7e9
    mon.feed(t_unix0, plane(heartbeat(FIXED_WING, ARDUPILOT)))
    for k in range(41):  # its heartbeat stops; its attitude goes on for 40 s
        att = mavlink2.MAVLink_attitude_message(1000 * k, 0.1, 0.05, 1.0, 0, 0, 0)
        mon.feed(t_unix0 + k, plane(att))
    mon.feed(t_unix0 + 40.5, other(heartbeat(FIXED_WING, ARDUPILOT)))
    assert list(mon.vehicles) == [(1, 1)] and mon.refused_vehicles == {(2, 1)}
    mon.feed(t_unix0 + 70.5, other(heartbeat(FIXED_WING, ARDUPILOT)))  # 30.5 s of silence
    assert list(mon.vehicles) == [(2, 1)] and mon.expired_vehicles == 1


def test_a_sender_known_by_its_attitude_that_says_it_is_a_ground_station_is_one():
    """Replay leaves out a sender whose HEARTBEATs are a ground station's; live does from the
    first one on."""
    mon, sender = monitor(), Sender(9, 1)
    t_unix0 = 1.7e9
    for t_ms, msg in flight(sender, 1000, 1):
        mon.feed(t_unix0 + t_ms / 1000.0, msg)
    mon.feed(t_unix0 + 1.01, sender(heartbeat(GCS, INVALID)))
    rows = 0
    for t_ms, msg in flight(sender, 1100, 5):
        rows += rows_of(mon.feed(t_unix0 + t_ms / 1000.0, msg))
    assert rows + rows_of(mon.flush()) == 0 and not mon.vehicles
    assert mon.why_no_rows() == (
        "13 messages from 1 sender, 6 ATTITUDE of ground stations ignored: nothing to derive"
    )


def test_without_rows_the_monitor_says_what_arrived():
    mon, plane = monitor(), Sender(4, 1)
    assert mon.why_no_rows() == "no message rows are made of arrived: nothing to derive"
    mon.feed(1.7e9, plane(heartbeat(FIXED_WING, ARDUPILOT)))
    mon.feed(1.7e9, _position(plane, 1000, 1500))
    mon.feed(1.7e9, Sender(5, 1)(heartbeat(FIXED_WING, ARDUPILOT)))
    assert mon.why_no_rows() == "3 messages from 2 senders, none an ATTITUDE: nothing to derive"


def _position(send: Sender, t_ms: int, vn_cms: int):
    return send(
        mavlink2.MAVLink_global_position_int_message(
            t_ms, 473_977_420, 85_455_940, 600_000, 100_000, vn_cms, 0, 0, 9000
        )
    )


def test_a_row_whose_velocity_is_late_is_emitted_at_its_deadline_holding_the_latest():
    config = Config()
    mon = LiveMonitor(config, config.derive, enum_names("ardupilotmega"), max_wait_s=0.25)
    plane, t0 = Sender(1, 1), 1_700_000_000.0
    mon.feed(t0, plane(heartbeat(FIXED_WING, ARDUPILOT)))
    mon.feed(t0, _position(plane, 1000, 1500))
    mon.feed(t0 + 0.1, _position(plane, 1100, 1500))
    # an attitude sample after the newest velocity: not bracketed until the next one comes
    att = mavlink2.MAVLink_attitude_message(1140, 0.1, 0.05, 1.0, 0, 0, 0)
    assert mon.feed(t0 + 0.14, plane(att)) == []
    assert mon.tick(t0 + 0.14 + 0.249) == []  # waiting: the velocity may still come
    (row,) = mon.tick(t0 + 0.14 + 0.25)  # no message arrived: the timer emits it
    assert len(row) == 1 and mon.unbracketed == 1
    assert abs(mon.unbracketed_age_max_s - 0.04) < 1e-9  # the held sample is 40 ms older
    assert abs(row.aligned.v_ground_ned[0, 0] - 15.0) < 1e-9  # the latest velocity, held
    assert mon.tick(t0 + 10.0) == [] and rows_of(mon.flush()) == 0


def test_rows_bracketed_in_time_wait_only_for_their_batch_and_are_not_counted():
    config = Config()
    mon = LiveMonitor(
        config, config.derive, enum_names("ardupilotmega"), batch_s=0.2, max_wait_s=0.3
    )
    plane, t0 = Sender(1, 1), 1_700_000_000.0
    mon.feed(t0, plane(heartbeat(FIXED_WING, ARDUPILOT)))
    rows = 0
    for t_ms, msg in flight(plane, 1000, 2):  # 10 Hz, each attitude bracketed at once
        rows += rows_of(mon.feed(t0 + (t_ms - 1000) / 1000.0, msg))
    assert rows == 0 and mon.tick(t0 + 0.199) == []
    assert rows_of(mon.tick(t0 + 0.2)) == 2 and mon.unbracketed == 0


def test_the_batch_never_outlasts_the_wait():
    config = Config()
    mon = LiveMonitor(
        config, config.derive, enum_names("ardupilotmega"), batch_s=5.0, max_wait_s=0.1
    )
    assert mon.batch_s == 0.1


def test_an_attitude_sample_waits_for_the_sources_the_registry_marks():
    # as they were written by hand: the velocity messages and the attitude quaternion
    assert COVERING == {"LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE_QUATERNION"}
    # a new ground-velocity candidate is waited for too, with no change to the monitor
    odometry = Candidate("TEST_ODOMETRY", "v_ground_ned")
    entries = tuple(
        dataclasses.replace(i, candidates=(*i.candidates, odometry))
        if i.column == "v_ground_ned"
        else i
        for i in INPUTS
    )
    assert covering(entries) == COVERING | {"TEST_ODOMETRY"}
