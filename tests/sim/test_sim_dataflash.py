"""The simulator's ``.bin`` writer: read back, it gives the tlog's derived table and the truth.

The same flight is written as a tlog and as a DataFlash log whose records fall at the times of
the tlog's messages (:func:`tlog_rates`). Both carry float32 values (ATT in degrees where
ATTITUDE has radians, XKF1 where LOCAL_POSITION_NED has the same metres per second), so the two
derived tables agree to float32 precision: about 1e-7 relative in the inputs, a few 1e-6 m/s and
1e-5 degrees in the derived quantities (a float32 unit vector error of 1e-7 rad on 23 m/s gives
2.3e-6 m/s; alpha and beta divide a small component by the airspeed). The tolerances below are
ten float32 ulps of those magnitudes; every numeric column of the export is held to them, the
wind estimate and its quality figures included.
"""

from __future__ import annotations

import numpy as np
import pytest

from mavframes import frames
from mavframes.ingest.logs.dataflash import read_dataflash
from mavframes.pipeline import read_log
from mavframes.sim import SimConfig, write_tlog
from mavframes.sim.dataflash import SECONDARY_CORE_ERROR, tlog_rates, write_bin
from mavframes.sinks.export import to_table
from mavframes.tables import WIND_SOURCES

from support.dataflash import dfreader_columns, same_values

ANGLE_TOL_DEG = 5e-5
SPEED_TOL_MPS = 2e-5
#: The one column that differs by design: the tlog's wind comes from WIND, the .bin's from XKF2
#: (a WIND_COV-like NED vector).
DIFFERENT_BY_DESIGN = {"wind_source"}


@pytest.fixture(scope="module")
def twin_logs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("twin")
    cfg = SimConfig(duration_s=180.0, wind_speed_mps=8.0, wind_from_deg=300.0, plan="tour")
    res_tlog = write_tlog(folder / "f.tlog", config=cfg, extra_streams=False)
    res_bin = write_bin(folder / "f.bin", cfg, rates_hz=tlog_rates(cfg), primary_switch_s=90.0)
    return cfg, res_tlog, res_bin, read_log(folder / "f.tlog"), read_log(folder / "f.bin")


#: Columns a .bin fills from another record than the tlog's message: VFR_HUD's ground speed is
#: the EKF velocity's horizontal length there (float32 parts), VFR_HUD's float in the tlog.
OTHER_RECORD_TOL = {"groundspeed_reported_mps": 1e-3}


def _tol(name: str) -> float:
    if name in OTHER_RECORD_TOL:
        return OTHER_RECORD_TOL[name]
    return ANGLE_TOL_DEG if name.endswith("_deg") else SPEED_TOL_MPS


def test_bin_and_tlog_give_the_same_derived_table(twin_logs):
    _, _, _, from_tlog, from_bin = twin_logs
    a, b = to_table(from_tlog.vehicles), to_table(from_bin.vehicles)
    assert a.column_names == b.column_names
    assert a.num_rows == b.num_rows == 1800
    checked = 0
    for name in a.column_names:
        x = a.column(name).to_numpy(zero_copy_only=False)
        y = b.column(name).to_numpy(zero_copy_only=False)
        if name in DIFFERENT_BY_DESIGN:
            continue
        if x.dtype.kind not in "fiu":
            assert (x == y).all(), name
            continue
        x, y = x.astype(np.float64), y.astype(np.float64)
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        diff = x - y
        if name in ("yaw_deg", "course_deg", "wind_from_deg"):  # 359.99999 and 0.0 are one angle
            diff = frames.wrap_180_deg(diff)
        assert np.nanmax(np.abs(diff), initial=0.0) <= _tol(name), name
        checked += 1
    assert checked > 40
    autopilot = {WIND_SOURCES.index("WIND"), WIND_SOURCES.index("WIND_COV")}
    for flight, src in ((from_tlog, "WIND"), (from_bin, "WIND_COV")):
        assert set(np.unique(flight.vehicles[0].wind_source)) == {WIND_SOURCES.index(src)}
        assert WIND_SOURCES.index(src) in autopilot


def test_bin_matches_the_truth_and_honours_the_primary_core(twin_logs):
    cfg, _, res, _, from_bin = twin_logs
    (d,) = from_bin.vehicles
    truth = res.truth
    assert len(d) == len(truth.t_s)
    np.testing.assert_allclose(d.aligned.t_boot_s, truth.t_boot_s, atol=1e-9)
    for name in ("alpha", "beta", "course", "crab", "flight_path", "air_flight_path"):
        err = np.rad2deg(frames.wrap_pi(getattr(d, name) - getattr(truth, name)))
        assert np.max(np.abs(err)) < 0.01, name
    np.testing.assert_allclose(d.airspeed_tas, truth.airspeed, atol=0.005)
    # Core 1 becomes primary at 90 s; before and after, the wind and velocity used are the
    # primary core's (the other core is off by SECONDARY_CORE_ERROR).
    np.testing.assert_allclose(d.wind_ned, truth.wind_ned, atol=0.005)
    np.testing.assert_allclose(d.aligned.v_ground_ned, truth.v_ground_ned, atol=0.005)
    log = read_dataflash(res.path, types=["XKF2"])
    core, vwn = log.records["XKF2"]["C"], log.column("XKF2", "VWN")
    late = log.records["XKF2"]["TimeUS"] > (cfg.boot_offset_s + 90.0) * 1e6
    off = SECONDARY_CORE_ERROR["wind_n_mps"]
    assert np.allclose(vwn[late & (core == 0)] - vwn[late & (core == 1)], off, atol=1e-4)
    # The simulator's truth in the .bin (SIM, SIM2, SIM_WIND_*) reads back as the truth.
    m = from_bin.source.messages
    np.testing.assert_allclose(m["SIM_TRUTH"]["wind_ned"][0], truth.wind_ned[0], atol=1e-6)
    sim_roll = d.aligned.sim_roll
    assert np.max(np.abs(np.rad2deg(frames.wrap_pi(sim_roll - truth.roll)))) < 0.006  # cdeg


def test_dfreader_reads_the_written_log(twin_logs, tmp_path):

    res = write_bin(tmp_path / "short.bin", SimConfig(duration_s=20.0))
    log = read_dataflash(res.path)
    reference = dfreader_columns(res.path)
    for name, n in res.counts.items():
        assert log.count(name) == n, name
        assert len(next(iter(reference[name].values()))) == n, name
    for name, cols in reference.items():
        for f, values in cols.items():
            assert same_values(log.column(name, f), values), (name, f)
    assert log.stats.skipped_bytes == log.stats.tail_bytes == 0
    assert res.counts["ATT"] == 20 * 25 and res.counts["XKF1"] == 2 * 20 * 25  # ArduPlane rates


def test_rates_are_checked(tmp_path):
    with pytest.raises(ValueError, match="unknown record"):
        write_bin(tmp_path / "x.bin", SimConfig(duration_s=5.0), rates_hz={"NOPE": 1.0})
    with pytest.raises(ValueError, match="finite"):
        write_bin(tmp_path / "x.bin", SimConfig(duration_s=5.0), rates_hz={"ATT": -1.0})
