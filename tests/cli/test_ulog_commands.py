"""``info``, ``export`` and ``replay`` on a PX4 ``.ulg`` through the one source interface."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from support.cli import mavframes
from support.rrd import Recording
from support.shared import PX4_BENCH_ULG, SHARED_ULOG, shared_log


@pytest.fixture(scope="module")
def bench():
    return shared_log(SHARED_ULOG / PX4_BENCH_ULG)


def test_info_shows_the_topics_read(bench):
    r = mavframes("info", bench)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "ulog" in out and "PX4" in out
    for topic, n in (("vehicle_attitude", 1298), ("vehicle_local_position", 636)):
        line = next(ln for ln in out.splitlines() if f" {topic} " in ln)
        assert str(n) in line
    assert "LOW_AIRSPEED 100%" in out  # a bench log: never flying


def test_export_and_replay(bench, tmp_path):
    r = mavframes("export", bench, "--out", tmp_path / "b.parquet")
    assert r.returncode == 0, r.stderr
    t = pq.read_table(tmp_path / "b.parquet").to_pydict()
    assert len(t["time_boot_s"]) == 1298
    assert np.isnan(np.asarray(t["alpha_deg"], dtype=float)).all()
    r = mavframes("replay", bench, "--rrd", tmp_path / "b.rrd")
    assert r.returncode == 0, r.stderr
    rec = Recording(tmp_path / "b.rrd")
    assert "/world/sys1_comp1/vehicle/v1/v2/body/axes" in rec.entities
    assert "/events/sys1_comp1" in rec.entities


def test_simulate_writes_tlog_and_ulog_of_one_flight(tmp_path):
    r = mavframes(
        "simulate", "--tlog", tmp_path / "s.tlog", "--ulog", tmp_path / "s.ulg",
        "--duration", "30", "--wind-speed", "6", "--wind-from", "200",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "s.ulg" in r.stdout and "s.tlog" in r.stdout
    tables = {}
    for ext in ("tlog", "ulg"):
        out = tmp_path / f"{ext}.parquet"
        r = mavframes("export", tmp_path / f"s.{ext}", "--out", out)
        assert r.returncode == 0, r.stderr
        tables[ext] = pq.read_table(out).to_pydict()
    t, u = tables["tlog"], tables["ulg"]
    assert len(t["alpha_deg"]) == len(u["alpha_deg"]) == 300
    for col in ("alpha_deg", "beta_deg", "course_deg", "airspeed_mps", "wind_from_deg"):
        np.testing.assert_allclose(u[col], t[col], atol=1e-4, err_msg=col)
    np.testing.assert_allclose(u["wind_from_deg"], 200.0, atol=1e-4)


def test_a_ulog_without_gps_replays_on_the_boot_clock(tmp_path):
    from mavframes.sim import SimConfig
    from mavframes.sim.ulog import write_ulog

    path = tmp_path / "nogps.ulg"
    write_ulog(path, config=SimConfig(duration_s=20.0), without=("vehicle_gps_position",))
    r = mavframes("replay", path, "--rrd", tmp_path / "n.rrd")
    assert r.returncode == 0, r.stderr
    assert "no GPS UTC time" in r.stdout
    rec = Recording(tmp_path / "n.rrd")
    assert "/world/sys1_comp1/vehicle/v1/v2/body/axes" in rec.entities
