"""Time alignment: interpolation, staleness, clocks, segments and vehicles, on hand-made columns."""

from __future__ import annotations

import numpy as np
import pytest

from mavframes.ingest.align import (
    align,
    attitude_segments,
    split_vehicles,
)
from mavframes.ingest.resample import sample_interp
from mavframes.tables import WIND_SOURCES, Undefined


def test_interpolation_is_linear_between_fresh_neighbours():
    t_src = np.array([0.0, 0.5, 1.0, 3.0])
    v = np.array([0.0, 5.0, 10.0, 30.0])
    out = sample_interp(t_src, v, np.array([0.25, 0.75, 1.4, 2.2, 3.9, 4.1, -0.5, -1.2]), 1.0)
    # 0.25, 0.75: halfway. 1.4: next neighbour 1.6 s away -> hold 10. 2.2: previous 1.2 s away,
    # next 0.8 s -> hold 30. 3.9: hold the last. 4.1: 1.1 s after the last -> NaN. -0.5: hold the
    # first. -1.2: too early -> NaN.
    np.testing.assert_allclose(out, [2.5, 7.5, 10.0, 30.0, 30.0, np.nan, 0.0, np.nan])


def test_interpolation_of_vectors_and_nan_values():
    t_src = np.array([0.0, 1.0])
    v = np.array([[0.0, 10.0, np.nan], [2.0, 20.0, 1.0]])
    out = sample_interp(t_src, v, np.array([0.5]), 2.0)
    assert out[0, 0] == 1.0 and out[0, 1] == 15.0 and np.isnan(out[0, 2])
    assert np.isnan(sample_interp(np.array([]), np.zeros((0, 3)), np.array([1.0]), 1.0)).all()


def test_segments_at_reboot_and_wall_clock_jump():
    t_boot = np.array([10.0, 10.1, 10.2, 0.5, 0.6, 0.7, 0.8])
    t_unix = np.array([100.0, 100.1, 100.2, 100.3, 100.4, 90.0, 90.1])
    np.testing.assert_array_equal(attitude_segments(t_boot, t_unix), [0, 0, 0, 1, 1, 2, 2])


def _cols(n, sysid=1, compid=1, **kw):
    base = {
        "sysid": np.full(n, sysid, np.uint8),
        "compid": np.full(n, compid, np.uint8),
        "t_boot_s": np.full(n, np.nan),
    }
    base.update(kw)
    return base


def _attitude(t_boot, t_unix, file_order, **kw):
    n = len(t_boot)
    return _cols(
        n,
        t_unix_s=np.asarray(t_unix, float),
        t_boot_s=np.asarray(t_boot, float),
        file_order=np.asarray(file_order),
        roll=np.zeros(n),
        pitch=np.zeros(n),
        yaw=np.zeros(n),
        omega_body=np.zeros((n, 3)),
        **kw,
    )


def test_boot_clock_is_used_when_both_have_it_even_if_the_wall_clock_is_sped_up():
    # A sped-up log: 10 s of boot time in 0.4 s of wall time. GLOBAL_POSITION_INT carries the
    # boot clock, so it aligns on it; on the wall clock it would look 25x too slow.
    t_boot = np.arange(0.0, 10.0, 0.1)
    t_unix = 1000.0 + t_boot / 25.0
    att = _attitude(t_boot, t_unix, file_order=np.arange(len(t_boot)) * 100)
    tb = np.arange(0.05, 10.0, 0.5)
    v = np.stack([tb, np.zeros_like(tb), np.zeros_like(tb)], axis=-1)  # v_n = t_boot
    gpi = _cols(
        len(tb),
        t_unix_s=1000.0 + tb / 25.0,
        t_boot_s=tb,
        file_order=np.searchsorted(t_boot, tb) * 100 + 50,
        lat_deg=np.full(len(tb), 47.0),
        lon_deg=np.full(len(tb), 8.0),
        alt_amsl_m=np.full(len(tb), 500.0),
        v_ground_ned=v,
    )
    (a,) = align({"ATTITUDE": att, "GLOBAL_POSITION_INT": gpi})
    inside = (t_boot >= tb[0]) & (t_boot <= tb[-1])
    np.testing.assert_allclose(a.v_ground_ned[inside, 0], t_boot[inside], atol=1e-9)
    # VFR_HUD has only the wall clock: aligned on it, with the staleness measured on it too.
    hud = _cols(
        3,
        t_unix_s=np.array([1000.0, 1000.2, 1000.4]),
        file_order=np.array([1, 5001, 9901]),
        airspeed_mps=np.array([10.0, 20.0, 30.0]),
        groundspeed_mps=np.zeros(3),
        heading=np.zeros(3),
    )
    (a,) = align({"ATTITUDE": att, "GLOBAL_POSITION_INT": gpi, "VFR_HUD": hud})
    np.testing.assert_allclose(a.airspeed_reported, 10.0 + 50.0 * (t_unix - 1000.0), atol=1e-9)


def test_reboot_never_interpolates_across_segments():
    # Boot 1: t_boot 100..101; boot 2 restarts at 0.0. The position source of boot 1 must not
    # be used in boot 2 even though its boot times (100.x) are far away anyway, and boot-2
    # sources with small boot times must not leak into boot 1.
    t_boot = np.array([100.0, 100.5, 101.0, 0.0, 0.5, 1.0])
    t_unix = 1000.0 + np.arange(6) * 0.5
    att = _attitude(t_boot, t_unix, file_order=np.arange(6) * 100)
    lpn = _cols(
        4,
        t_unix_s=np.array([1000.2, 1001.0, 1001.7, 1002.2]),
        t_boot_s=np.array([100.2, 101.0, 0.2, 0.7]),
        file_order=np.array([50, 250, 350, 450]),
        position_ned=np.array([[1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0], [4.0, 0, 0]]),
        v_ground_ned=np.zeros((4, 3)),
    )
    (a,) = align({"ATTITUDE": att, "LOCAL_POSITION_NED": lpn})
    np.testing.assert_array_equal(a.segment, [0, 0, 0, 1, 1, 1])
    # Boot 2, t = 0.0 -> hold 3 (0.2 s later); 0.5 -> 3.6; 1.0 -> hold 4.
    np.testing.assert_allclose(a.position_ned[3:, 0], [3.0, 3.6, 4.0])
    # Boot 1, t = 100.0 -> hold 1; 100.5 -> between 100.2 and 101.0; 101.0 -> 2.
    np.testing.assert_allclose(a.position_ned[:3, 0], [1.0, 1.0 + 0.3 / 0.8, 2.0])


def test_vehicles_split_and_ground_stations_ignored():
    att = {
        k: np.concatenate([a[k], b[k]])
        for a, b in [
            (
                _attitude([1.0, 2.0], [10.0, 11.0], [0, 200]),
                _attitude([1.5, 2.5], [10.5, 11.5], [100, 300]),
            )
        ]
        for k in a
    }
    att["sysid"] = np.array([1, 1, 2, 2], np.uint8)
    hb = _cols(
        3,
        t_unix_s=np.array([9.0, 9.1, 9.2]),
        file_order=np.array([-3, -2, -1]),
        type=np.array([1, 6, 6]),
        autopilot=np.array([3, 8, 8]),
    )
    hb["sysid"] = np.array([1, 2, 255], np.uint8)
    groups = split_vehicles({"ATTITUDE": att, "HEARTBEAT": hb})
    # sysid 2 calls itself a GCS (type 6): left out; 255 sends no attitude: never a vehicle.
    assert list(groups) == [(1, 1)]
    assert len(groups[(1, 1)]["ATTITUDE"]["t_unix_s"]) == 2


def test_senders_told_apart_by_sysid_and_compid():
    # (1, 1), (1, 255) and (2, 1): every pair its own vehicle, with exactly its own rows; a
    # message only one sender sent is that sender's whole column.
    t = np.arange(6.0)
    att = _attitude(t, 100.0 + t, np.arange(6))
    att["sysid"] = np.array([1, 1, 2, 1, 2, 1], np.uint8)
    att["compid"] = np.array([1, 255, 1, 1, 1, 255], np.uint8)
    hud = _cols(2, sysid=2, compid=1, t_unix_s=np.array([100.5, 101.5]))
    groups = split_vehicles({"ATTITUDE": att, "VFR_HUD": hud})
    assert list(groups) == [(1, 1), (1, 255), (2, 1)]
    for (sysid, compid), rows in (((1, 1), [0, 3]), ((1, 255), [1, 5]), ((2, 1), [2, 4])):
        np.testing.assert_array_equal(groups[(sysid, compid)]["ATTITUDE"]["t_boot_s"], t[rows])
    assert "VFR_HUD" in groups[(2, 1)] and "VFR_HUD" not in groups[(1, 1)]
    np.testing.assert_array_equal(groups[(2, 1)]["VFR_HUD"]["t_unix_s"], [100.5, 101.5])


def test_wind_sources_and_flags():
    att = _attitude([0.0, 1.0, 2.0, 3.0], [10.0, 11.0, 12.0, 13.0], [0, 100, 200, 300])
    wind = _cols(
        2,
        t_unix_s=np.array([10.0, 11.0]),
        file_order=np.array([10, 110]),
        wind_ned=np.array([[0.0, 8.0, 0.0], [0.0, 8.0, 0.0]]),
    )
    cov = _cols(
        4,
        t_unix_s=np.array([10.0, 11.0, 12.0, 13.0]),
        t_boot_s=np.array([0.0, 1.0, 2.0, 3.0]),
        file_order=np.array([20, 120, 220, 320]),
        wind_ned=np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [2.0, 2.0, 0.0], [np.nan] * 3]),
        var_horiz=np.zeros(4),
        var_vert=np.zeros(4),
    )
    (a,) = align({"ATTITUDE": att, "WIND": wind, "WIND_COV": cov})
    names = [WIND_SOURCES[i] for i in a.wind_autopilot_source]
    # auto: WIND where fresh (rows 0, 1, and row 2 holds WIND's last sample, 1 s old), then
    # WIND_COV; row 3 has neither (WIND 2 s old, WIND_COV NaN).
    assert names == ["WIND", "WIND", "WIND", "none"]
    assert a.undefined[3] & Undefined.STALE_WIND and not a.undefined[0] & Undefined.STALE_WIND
    (b,) = align({"ATTITUDE": att, "WIND": wind, "WIND_COV": cov}, wind_source="WIND_COV")
    assert [WIND_SOURCES[i] for i in b.wind_autopilot_source] == ["WIND_COV"] * 3 + ["none"]
    np.testing.assert_allclose(b.wind_autopilot_ned[2], [2.0, 2.0, 0.0])
    (c,) = align({"ATTITUDE": att})
    assert (c.undefined & Undefined.NO_WIND).all() and (c.undefined & Undefined.NO_VELOCITY).all()
    assert np.isnan(c.wind_autopilot_ned).all() and (c.wind_autopilot_source == 0).all()


def test_position_from_global_position_relative_to_first_fix():
    att = _attitude([0.0, 1.0], [10.0, 11.0], [0, 100])
    gpi = _cols(
        3,
        t_unix_s=np.array([9.9, 10.0, 11.0]),
        t_boot_s=np.array([-0.1, 0.0, 1.0]),
        file_order=np.array([-10, 10, 110]),
        lat_deg=np.array([0.0, 47.0, 47.0 + 1e-4]),
        lon_deg=np.array([0.0, 8.0, 8.0]),
        alt_amsl_m=np.array([0.0, 500.0, 510.0]),
        v_ground_ned=np.zeros((3, 3)),
    )
    (a,) = align({"ATTITUDE": att, "GLOBAL_POSITION_INT": gpi})
    # 1e-4 deg of latitude is 11.13 m north; 10 m higher is -10 m down; (0, 0) is "no fix".
    np.testing.assert_allclose(a.position_ned[0], [0.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(a.position_ned[1], [11.1319, 0.0, -10.0], atol=1e-3)
    assert a.alt_amsl_m[1] == pytest.approx(510.0)
