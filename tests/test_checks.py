"""Cross-checks and flags, held to faults of known time span and to real autopilot logs."""

from __future__ import annotations

import numpy as np
import pytest

from mavframes.checks import CheckConfig, check, spans
from mavframes.pipeline import read_log
from mavframes.sim import SimConfig, write_tlog
from mavframes.sim.flight import Flight

from support.tamper import rewrite_tlog

SIM = SimConfig(duration_s=240.0, wind_speed_mps=7.0, wind_from_deg=250.0)
T0 = SIM.start_unix_s + SIM.boot_offset_s  # the tlog clock at flight time 0


def _flags(path, **cfg):
    (d,) = read_log(path).vehicles
    return d, check(d, CheckConfig(**cfg))


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    path = tmp_path_factory.mktemp("checks") / "clean.tlog"
    write_tlog(path, config=SIM, extra_streams=False)
    return path


def test_spans_by_hand():
    t = np.arange(10.0)
    c = np.array([0, 1, 1, 1, 0, 1, 0, 1, 1, 1], bool)
    assert spans(c, t, hold_s=2.0) == [(1, 4), (7, 10)]
    assert spans(c, t, hold_s=2.5) == []
    assert spans(c, t, hold_s=0.0) == [(1, 4), (5, 6), (7, 10)]
    assert spans(np.zeros(5, bool), t[:5], 0.0) == []


def test_a_clean_flight_raises_no_flag_but_its_slips(clean):
    """The tour's steady-heading slips (+-6 deg, 20 s each; one in these 240 s) are where the
    wind filter cannot fuse its synthetic sideslip: WIND_COASTING there, nothing else anywhere."""
    d, flags = _flags(clean)
    assert {f.kind for f in flags} == {"WIND_COASTING"}
    flight = Flight(SIM)
    slips = [
        (float(a), float(a + s.duration_s))
        for s, a in zip(flight.segments, flight.profile.starts, strict=True)
        if s.name.startswith("sideslip") and a + s.duration_s < SIM.duration_s
    ]
    assert len(flags) == len(slips) == 1
    for f, (a, b) in zip(flags, slips, strict=True):
        start, stop = f.t_start_s - SIM.boot_offset_s, f.t_stop_s - SIM.boot_offset_s
        assert a < start < a + 8.0 and b - 2.0 < stop < b + 6.0, (start, stop, a, b)
        assert "cross-check only" in f.detail  # the sim sends WIND: that is the wind in use
    r = d.residuals.airspeed_minus_tas_mps
    assert np.nanmax(np.abs(r)) < 0.05  # the triangle closes: |V_g - V_w| = TAS


def test_a_blocked_pitot_is_flagged_for_its_span(clean, tmp_path):
    def block(t, msg):  # the pitot reads 0.3 m/s from 100 s to 130 s of flight
        if msg.get_type() == "VFR_HUD" and 100.0 <= t - T0 < 130.0:
            msg.airspeed = 0.3
        return msg

    d, flags = _flags(rewrite_tlog(clean, tmp_path / "pitot.tlog", block))
    dead = [f for f in flags if f.kind == "DEAD_PITOT"]
    assert len(dead) == 1
    start = dead[0].t_start_s - SIM.boot_offset_s
    stop = dead[0].t_stop_s - SIM.boot_offset_s
    assert 99.9 <= start <= 100.5 and 129.5 <= stop <= 130.1
    # The detail gives the highest reading in the span: below the dead-pitot threshold (3 m/s).
    assert float(dead[0].detail.split("reads ")[1].split(" m/s")[0]) < 3.0
    # ... and the wind triangle does not close there: V_a from the wind is ~22 m/s, TAS ~0.3.
    opened = [f for f in flags if f.kind == "TRIANGLE_OPEN"]
    assert opened and all(95 <= f.t_start_s - SIM.boot_offset_s <= 131 for f in opened)


def test_a_wind_sent_the_wrong_way_round_is_flagged(clean, tmp_path):
    def reverse(t, msg):  # "from" sent as "toward": 180 deg off
        if msg.get_type() == "WIND":
            msg.direction = (msg.direction + 360.0) % 360.0 - 180.0
        return msg

    d, flags = _flags(rewrite_tlog(clean, tmp_path / "reversed.tlog", reverse))
    rev = [f for f in flags if f.kind == "WIND_REVERSED"]
    assert rev, [f.kind for f in flags]
    covered = sum(f.duration_s for f in rev)
    assert covered > 0.5 * SIM.duration_s  # wherever the estimate is trusted
    assert float(rev[0].detail.split(" deg")[0].rsplit(" ", 1)[1]) > 170.0
    assert "TRIANGLE_OPEN" in {f.kind for f in flags}  # V_a from a reversed wind is off too


def test_a_dropped_velocity_stream_is_flagged_stale(clean, tmp_path):
    def drop(t, msg):  # no position/velocity messages from 60 s to 75 s
        if msg.get_type() in ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED") and 60 <= t - T0 < 75:
            return None
        return msg

    d, flags = _flags(rewrite_tlog(clean, tmp_path / "gap.tlog", drop))
    stale = [f for f in flags if f.kind == "STALE"]
    assert len(stale) == 1
    # NaN from 1 s (the staleness limit) after the last sample to 1 s before the next.
    assert 60.5 <= stale[0].t_start_s - SIM.boot_offset_s <= 61.5
    assert 73.5 <= stale[0].t_stop_s - SIM.boot_offset_s <= 74.5
    assert "STALE_VELOCITY" in stale[0].detail


def test_matrixpilot_velocity_disagrees_with_its_own_gps(shared_tlog):
    # MatrixPilot sends GLOBAL_POSITION_INT.vx with the wrong sign (north is negative): its
    # course is ~180 deg from GPS_RAW_INT's course over ground, while its heading agrees with
    # the GPS. The frames cannot be right with that velocity, and mavframes says so. (Spans
    # unmerged: the medians are those of each stretch, not of a whole boot.)
    d, flags = _flags(shared_tlog("matrixpilot_udb_fw_crcerrs.tlog"), merge_gap_s=0.0)
    mismatch = [f for f in flags if f.kind == "VELOCITY_MISMATCH"]
    assert sum(f.duration_s for f in mismatch) > 200
    worst = max(float(f.detail.split(" deg")[0].rsplit(" ", 1)[1]) for f in mismatch)
    assert worst > 150.0


@pytest.mark.parametrize(
    "name",
    ["ap_plane47_sitl_wind8_from270.tlog", "ap_plane45_sitl_arspd.tlog",
     "ap_quadplane310_sitl_uavlogviewer.tlog"],
)  # fmt: skip
def test_healthy_ardupilot_logs_raise_no_convention_or_sensor_flag(shared_tlog, name):
    d, flags = _flags(shared_tlog(name))
    kinds = {f.kind for f in flags}
    assert not kinds & {"WIND_REVERSED", "DEAD_PITOT", "VELOCITY_MISMATCH"}, flags


def test_flags_reach_the_recording_and_info(clean, tmp_path):
    from support.cli import mavframes
    from support.rrd import Recording

    def reverse(t, msg):
        if msg.get_type() == "WIND":
            msg.direction = (msg.direction + 360.0) % 360.0 - 180.0
        return msg

    log = rewrite_tlog(clean, tmp_path / "reversed.tlog", reverse)
    _, flags = _flags(log)
    n_rev = sum(f.kind == "WIND_REVERSED" for f in flags)
    r = mavframes("replay", log, "--rrd", tmp_path / "r.rrd")
    assert r.returncode == 0, r.stderr
    assert "WIND_REVERSED" in r.stdout  # the summary lists it
    rec = Recording(tmp_path / "r.rrd")
    markers = rec.column("/plots/wind_from/sys1_comp1/flags/WIND_REVERSED", "Scalars:scalars")
    assert len(markers) == 2 * n_rev  # start and end of each span
    texts = rec.column("/events/sys1_comp1", "TextLog:text").cells
    levels = rec.column("/events/sys1_comp1", "TextLog:level").cells
    warned = [t[0] for t, lv in zip(texts, levels, strict=True) if lv[0] == "WARN"]
    assert sum("WIND_REVERSED" in t for t in warned) == n_rev
    info = mavframes("info", log, env={"COLUMNS": "200"})
    assert info.stdout.count("WIND_REVERSED") == n_rev


def test_spans_of_one_flag_close_together_are_one():
    t = np.arange(40.0)
    c = np.zeros(40, bool)
    c[2:6] = c[12:16] = c[30:35] = True  # held 3 s, 3 s and 4 s; gaps 7 s and 15 s
    assert spans(c, t, hold_s=2.0, merge_gap_s=8.0) == [(2, 16), (30, 35)]
    assert spans(c, t, hold_s=2.0, merge_gap_s=20.0) == [(2, 35)]
    assert spans(c, t, hold_s=2.0, merge_gap_s=0.0) == [(2, 6), (12, 16), (30, 35)]
    # A short blip between held runs is not a run of its own and does not bridge them.
    c2 = c.copy()
    c2[20] = True
    assert spans(c2, t, hold_s=2.0, merge_gap_s=8.0) == [(2, 16), (30, 35)]
    # Never across a reboot (a new segment), nor backwards in time.
    segment = (np.arange(40) >= 10).astype(np.int32)
    assert spans(c, t, hold_s=2.0, merge_gap_s=20.0, segment=segment) == [(2, 6), (12, 35)]
    t_back = np.concatenate([np.arange(10.0) + 100.0, np.arange(30.0)])
    assert spans(c, t_back, hold_s=2.0, merge_gap_s=20.0) == [(2, 6), (12, 35)]


def test_matrixpilot_flags_are_one_per_fault_and_boot(shared_tlog):
    """MatrixPilot's wrong-signed velocity gave 24 VELOCITY_MISMATCH spans over two boots."""
    flight = read_log(shared_tlog("matrixpilot_udb_fw_crcerrs.tlog"))
    (d,) = flight.vehicles
    flags = check(d)
    mismatch = [f for f in flags if f.kind == "VELOCITY_MISMATCH"]
    assert len(mismatch) == len(np.unique(d.aligned.segment[[f.start_row for f in mismatch]]))
    assert len(mismatch) <= 2
    for f in flags:  # each span lies within one boot and runs forward
        assert d.aligned.segment[f.start_row] == d.aligned.segment[f.stop_row - 1]
        assert f.duration_s > 0
    single = check(d, CheckConfig(merge_gap_s=0.0))
    assert len([f for f in single if f.kind == "VELOCITY_MISMATCH"]) > 10


def test_each_kind_of_flag_names_its_plot_and_value(clean):
    from mavframes.sinks.rerun_flags import flag_path
    from mavframes.sinks.rerun_scene import PLOT_SPECS
    from mavframes.tables import FLAG_KIND_ENTRIES, FLAG_KINDS

    # the kinds and their plots as they were written by hand, worked out again here
    assert FLAG_KINDS == (
        "DEAD_PITOT", "TRIANGLE_OPEN", "WIND_REVERSED", "VELOCITY_MISMATCH", "STALE",
        "WIND_COASTING",
    )  # fmt: skip
    assert {k.name: k.plot for k in FLAG_KIND_ENTRIES} == {
        "DEAD_PITOT": "airspeed", "TRIANGLE_OPEN": "airspeed", "WIND_REVERSED": "wind_from",
        "VELOCITY_MISMATCH": "heading", "STALE": "groundspeed", "WIND_COASTING": "estimate",
    }  # fmt: skip
    assert {k.plot for k in FLAG_KIND_ENTRIES} <= {p.key for p in PLOT_SPECS}
    assert flag_path("STALE", "sys1_comp1") == "/plots/groundspeed/sys1_comp1/flags/STALE"
    d, flags = _flags(clean)
    assert {f.kind for f in flags} <= set(FLAG_KINDS)
    # the markers' values, in each plot's unit
    sigma = d.wind_estimate.wind_sigma_ned
    want = {
        "DEAD_PITOT": d.aligned.airspeed_reported, "TRIANGLE_OPEN": d.airspeed_tas,
        "WIND_REVERSED": d.wind_from_deg, "VELOCITY_MISMATCH": np.degrees(d.course),
        "STALE": d.groundspeed_3d, "WIND_COASTING": np.maximum(sigma[:, 0], sigma[:, 1]),
    }  # fmt: skip
    for k in FLAG_KIND_ENTRIES:
        np.testing.assert_array_equal(k.value(d), want[k.name])
