"""``info``, ``export``, ``replay`` and ``simulate --bin`` on ArduPilot DataFlash logs."""

from __future__ import annotations

import re

import numpy as np
import pyarrow.parquet as pq

from support.cli import mavframes
from support.dataflash import shared_bin
from support.rrd import Recording
from support.shared import PLANE45_BIN, PLANE47_WIND_BIN


def _count(out: str, name: str) -> int:
    """The record count in the row of ``name`` of info's rates table (``│ ATT │ 15863 │ ...``)."""
    rows = (re.match(rf"^\W*{name}\W+(\d+)\W", ln) for ln in out.splitlines())
    return int(next(m for m in rows if m).group(1))


def test_info_shows_the_record_counts():
    r = mavframes("info", shared_bin(PLANE47_WIND_BIN))
    assert r.returncode == 0, r.stderr
    assert "dataflash" in r.stdout and "FIXED_WING" in r.stdout
    for name, n in (("ATT", 15_863), ("XKF1", 31_726), ("SIM2", 31_725), ("GPS", 3_172)):
        assert _count(r.stdout, name) == n, name
    assert "WIND_COV 100%" in r.stdout


def test_export_and_replay(tmp_path):
    path = shared_bin(PLANE45_BIN)
    r = mavframes("export", path, "--out", tmp_path / "p.parquet")
    assert r.returncode == 0, r.stderr
    t = pq.read_table(tmp_path / "p.parquet").to_pydict()
    assert len(t["time_boot_s"]) == 654  # one row per ATT record
    assert set(t["wind_source"]) == {"WIND_COV"}
    assert np.isfinite(np.asarray(t["alpha_deg"], dtype=float)).sum() > 300
    r = mavframes("replay", path, "--rrd", tmp_path / "p.rrd")
    assert r.returncode == 0, r.stderr
    rec = Recording(tmp_path / "p.rrd")
    assert "/world/sys1_comp1/vehicle/v1/v2/body/axes" in rec.entities


def test_simulate_writes_the_flight_as_a_bin(tmp_path):
    r = mavframes(
        "simulate", "--tlog", tmp_path / "s.tlog", "--bin", tmp_path / "s.bin",
        "--duration", "30", "--wind-speed", "6", "--wind-from", "200",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "s.bin" in r.stdout and "s.tlog" in r.stdout
    tables = {}
    for ext in ("tlog", "bin"):
        r = mavframes("export", tmp_path / f"s.{ext}", "--out", tmp_path / f"{ext}.parquet")
        assert r.returncode == 0, r.stderr
        tables[ext] = pq.read_table(tmp_path / f"{ext}.parquet").to_pydict()
    t, b = tables["tlog"], tables["bin"]
    assert len(t["alpha_deg"]) == 300 and len(b["alpha_deg"]) == 750  # ATTITUDE 10 Hz, ATT 25 Hz
    # every 200 ms both logs have an attitude sample; there the tables agree to the
    # interpolation of the other inputs (0.01 deg, 0.005 m/s: the simulator-truth tolerances)
    ms_t, ms_b = (np.rint(np.asarray(x["time_boot_s"]) * 1000).astype(int) for x in (t, b))
    common, it, ib = np.intersect1d(ms_t, ms_b, return_indices=True)
    assert len(common) == 150
    for col, tol in (("alpha_deg", 0.01), ("beta_deg", 0.01), ("airspeed_mps", 0.005)):
        x, y = np.asarray(t[col])[it], np.asarray(b[col])[ib]
        np.testing.assert_allclose(y, x, atol=tol, err_msg=col)
    np.testing.assert_allclose(np.asarray(b["wind_from_deg"]), 200.0, atol=1e-3)


def test_a_bin_without_attitude_is_one_clear_error(tmp_path):
    head = shared_bin(PLANE45_BIN).read_bytes()[:4000]  # the formats only
    p = tmp_path / "formats.bin"
    p.write_bytes(head)
    r = mavframes("info", p)
    assert r.returncode == 2
    assert "without ATT" in r.stderr and len(r.stderr.strip().splitlines()) == 1
