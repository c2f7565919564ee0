"""The input registry drives alignment: a source declared only in a registry entry is aligned.

Each test builds its own registry (the shipped one with one entry changed) and hands it to
``align_vehicle``; nothing in ``ingest/align.py`` names the new source.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mavframes.ingest import columns
from mavframes.ingest.align import align_vehicle
from mavframes.ingest.inputs import (
    BY_NAME,
    INPUTS,
    MESSAGES,
    Candidate,
    Input,
    Message,
    check,
    input_of,
    to_si,
)
from mavframes.tables import WIND_SOURCES, Undefined, Vehicle

VEHICLE = Vehicle(1, 1)


def _with(entry: Input) -> tuple[Input, ...]:
    """The shipped registry with ``entry`` in place of the one for the same column."""
    return tuple(entry if i.column == entry.column else i for i in INPUTS)


def _attitude(t_boot_s):
    t = np.asarray(t_boot_s, float)
    n = len(t)
    return {
        "t_unix_s": 1000.0 + t,
        "t_boot_s": t,
        "file_order": np.arange(n) * 100,
        "roll": np.zeros(n),
        "pitch": np.zeros(n),
        "yaw": np.zeros(n),
        "omega_body": np.zeros((n, 3)),
    }


def _samples(t_boot_s, **columns):
    t = np.asarray(t_boot_s, float)
    return {"t_unix_s": 1000.0 + t, "t_boot_s": t, "file_order": t * 100 + 50, **columns}


def _v(vn):
    vn = np.asarray(vn, float)
    return np.stack([vn, np.zeros_like(vn), np.zeros_like(vn)], axis=-1)


ROWS_T = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]


def test_a_velocity_source_declared_only_in_the_registry_fills_the_rows_the_others_leave():
    velocity = input_of("v_ground_ned")
    odometry = Candidate("TEST_ODOMETRY", "v_ground_ned")
    inputs = _with(dataclasses.replace(velocity, candidates=(*velocity.candidates, odometry)))
    odometry_message = Message("TEST_ODOMETRY", columns.local_position_ned)
    check(inputs, (*MESSAGES, odometry_message))  # a valid entry
    msgs = {
        "ATTITUDE": _attitude(ROWS_T),
        # LOCAL_POSITION_NED covers t 0..2 (then stale), GLOBAL_POSITION_INT is not sent,
        # the new source covers everything at 20 m/s north.
        "LOCAL_POSITION_NED": _samples(
            [0.0, 1.0, 2.0], v_ground_ned=_v([10.0, 11.0, 12.0]), position_ned=np.zeros((3, 3))
        ),
        "TEST_ODOMETRY": _samples(ROWS_T, v_ground_ned=_v([20.0] * 6)),
    }
    a = align_vehicle(VEHICLE, msgs, inputs=inputs)
    # preferred where fresh (t 3 still holds t 2's sample: 1 s old), the new source after it
    np.testing.assert_array_equal(a.v_ground_ned[:, 0], [10.0, 11.0, 12.0, 12.0, 20.0, 20.0])
    assert a.sources.velocity == ("LOCAL_POSITION_NED", "TEST_ODOMETRY")
    assert not (a.undefined & (Undefined.STALE_VELOCITY | Undefined.NO_VELOCITY)).any()
    # the shipped registry does not know it: the same rows are stale there
    b = align_vehicle(VEHICLE, msgs)
    assert np.isnan(b.v_ground_ned[4:]).all() and b.sources.velocity == ("LOCAL_POSITION_NED",)
    assert (b.undefined[4:] & Undefined.STALE_VELOCITY).all()


def test_the_registry_order_decides_which_wind_wins():
    wind = input_of("wind_autopilot_ned")
    swapped = _with(dataclasses.replace(wind, candidates=wind.candidates[::-1]))
    msgs = {
        "ATTITUDE": _attitude(ROWS_T),
        "WIND": _samples(ROWS_T, wind_ned=np.tile([0.0, 8.0, 0.0], (6, 1))),
        "WIND_COV": _samples(ROWS_T[:2], wind_ned=np.tile([1.0, 1.0, 0.0], (2, 1))),
    }
    shipped = align_vehicle(VEHICLE, msgs)
    assert [WIND_SOURCES[i] for i in shipped.wind_autopilot_source] == ["WIND"] * 6
    a = align_vehicle(VEHICLE, msgs, inputs=swapped)
    # WIND_COV first where fresh (t 0, 1 and t 2 holding t 1's sample), WIND after
    assert [WIND_SOURCES[i] for i in a.wind_autopilot_source] == ["WIND_COV"] * 3 + ["WIND"] * 3
    np.testing.assert_array_equal(a.wind_autopilot_ned[2], [1.0, 1.0, 0.0])
    np.testing.assert_array_equal(a.wind_autopilot_ned[3], [0.0, 8.0, 0.0])
    assert a.sources.wind == ("WIND_COV", "WIND")
    # naming one message still takes only that one, whatever the order
    b = align_vehicle(VEHICLE, msgs, wind_source="WIND", inputs=swapped)
    assert [WIND_SOURCES[i] for i in b.wind_autopilot_source] == ["WIND"] * 6


def test_an_entry_s_own_staleness_limit_and_flag():
    airspeed = input_of("airspeed_reported")
    short = _with(dataclasses.replace(airspeed, max_gap_s=0.25))
    hud = _samples([0.0, 2.0], airspeed_mps=np.array([15.0, 17.0]), groundspeed_mps=np.zeros(2))
    msgs = {"ATTITUDE": _attitude([0.0, 0.2, 0.5, 1.0, 1.9]), "VFR_HUD": hud}
    # [align] stale_s (1 s) everywhere else; VFR_HUD's samples 0.25 s at most here
    a = align_vehicle(VEHICLE, msgs, stale_s=1.0, inputs=short)
    np.testing.assert_array_equal(a.airspeed_reported, [15.0, 15.0, np.nan, np.nan, 17.0])
    flagged = (a.undefined & Undefined.NO_AIRSPEED_REPORT) != 0
    np.testing.assert_array_equal(flagged, [False, False, True, True, False])
    np.testing.assert_array_equal(a.groundspeed_reported, [0.0, 0.0, 0.0, 0.0, 0.0])
    b = align_vehicle(VEHICLE, msgs, stale_s=1.0)
    # with 1 s: held near one sample, interpolated where both are within 1 s (t 1)
    np.testing.assert_allclose(b.airspeed_reported, [15.0, 15.0, 15.0, 16.0, 17.0])


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"column": "no_such_column"}, "not a field of Aligned"),
        ({"provenance": "no_such_source"}, "not a field of Sources"),
        ({"candidates": (Candidate("NOT_READ", "x"),)}, "not in MESSAGES"),
        ({"candidates": ()}, "no candidate"),
    ],
)
def test_a_broken_entry_is_refused(change, message):
    bad = dataclasses.replace(input_of("v_ground_ned"), **change)
    with pytest.raises(ValueError, match=message):
        check(_with(bad) if "column" not in change else (*INPUTS, bad))


def test_a_coded_wind_source_needs_its_code():
    wind = input_of("wind_autopilot_ned")
    new = dataclasses.replace(wind, candidates=(*wind.candidates, Candidate("TEST_WIND", "w")))
    with pytest.raises(ValueError, match="no code in WIND_SOURCES"):
        check(_with(new), (*MESSAGES, Message("TEST_WIND", columns.wind_cov)))


def test_each_message_read_names_its_converter():
    """The converters as they were listed by hand beside the registry, written out here."""
    c = columns
    assert {m.name: m.convert for m in MESSAGES} == {
        "HEARTBEAT": c.heartbeat, "ATTITUDE": c.attitude,
        "ATTITUDE_QUATERNION": c.attitude_quaternion, "VFR_HUD": c.vfr_hud,
        "GLOBAL_POSITION_INT": c.global_position_int, "LOCAL_POSITION_NED": c.local_position_ned,
        "GPS_RAW_INT": c.gps_raw_int, "WIND": c.wind, "WIND_COV": c.wind_cov,
        "AOA_SSA": c.aoa_ssa, "SCALED_PRESSURE": c.scaled_pressure,
        "SYSTEM_TIME": c.system_time, "SIMSTATE": c.simstate, "STATUSTEXT": c.statustext,
        "PARAM_VALUE": c.param_value, "AUTOPILOT_VERSION": c.autopilot_version,
        "SCALED_IMU": c.imu, "RAW_IMU": c.imu,
    }  # fmt: skip
    assert list(BY_NAME) == [m.name for m in MESSAGES]


def test_to_si_runs_the_entry_s_converter_and_keeps_the_identity_columns():
    raw = {
        "t_unix_s": np.array([1.0, 2.0]), "sysid": np.array([1, 1]), "compid": np.array([1, 1]),
        "seq": np.array([7, 8]), "time_boot_ms": np.array([1000, 1500]),
        "press_abs": np.array([1013.25, 1000.0]), "temperature": np.array([1500, 2000]),
        "press_diff": np.array([0.5, 0.0]),
    }  # fmt: skip
    out = to_si("SCALED_PRESSURE", raw)
    assert set(out) == {"t_unix_s", "sysid", "compid", "seq", "t_boot_s", "press_abs_pa",
                        "temperature_k", "press_diff_pa"}  # fmt: skip
    np.testing.assert_allclose(out["press_abs_pa"], [101325.0, 100000.0])
    np.testing.assert_allclose(out["temperature_k"], [288.15, 293.15])
    np.testing.assert_array_equal(out["t_boot_s"], [1.0, 1.5])
    np.testing.assert_array_equal(out["seq"], [7, 8])
    with pytest.raises(KeyError):
        to_si("NOT_READ", raw)
