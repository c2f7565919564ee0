"""``simulate``: tlogs, the replay logs, and one flight written in every format."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from mavframes.ingest.logs.tlog import decode_tlog

from support.cli import mavframes, one_line_error


def test_simulate_writes_tlogs_and_the_replay_logs(tmp_path):
    tlog = tmp_path / "sim.tlog"
    r = mavframes("simulate", "--tlog", tlog, "--duration", "30", "--wind-speed", "3")
    assert r.returncode == 0, r.stderr
    log = decode_tlog(tlog)
    assert len(log.messages["ATTITUDE"]["t_unix_s"]) == 300  # 10 Hz for 30 s
    assert log.stats.per_type.get("SYS_STATUS", 0) > 0  # ArduPlane's other streams
    r = mavframes("simulate", "--tlog", tmp_path / "bare.tlog", "--duration", "10",
                  "--no-extra-streams")  # fmt: skip
    assert "SYS_STATUS" not in decode_tlog(tmp_path / "bare.tlog").stats.per_type
    r = mavframes("simulate", "--replay-logs", tmp_path / "logs")
    assert r.returncode == 0
    files = sorted(p.name for p in (tmp_path / "logs").iterdir())
    assert files == ["calm.tlog", "crosswind.tlog", "turns.tlog"]
    assert sum(p.stat().st_size for p in (tmp_path / "logs").iterdir()) < 2e6
    assert "plan" in one_line_error(mavframes("simulate", "--tlog", tlog, "--plan", "loops"))
    assert "udpin" in one_line_error(mavframes("simulate", "--out", "bogus:1:2"))


@pytest.mark.parametrize(
    ("fmt", "flag", "rows", "common", "tolerances", "wind_from_tol_deg"),
    [
        # ATT at 25 Hz against ATTITUDE at 10 Hz: every 200 ms both logs have an attitude
        # sample; there the tables agree to the interpolation of the other inputs (0.01 deg,
        # 0.005 m/s: the simulator-truth tolerances)
        pytest.param(
            "bin", "--bin", 750, 150,
            {"alpha_deg": 0.01, "beta_deg": 0.01, "airspeed_mps": 0.005}, 1e-3, id="bin",
        ),
        # the ULog's attitude rows are the tlog's
        pytest.param(
            "ulg", "--ulog", 300, 300,
            dict.fromkeys(
                ("alpha_deg", "beta_deg", "course_deg", "airspeed_mps", "wind_from_deg"), 1e-4
            ),
            1e-4, id="ulg",
        ),
    ],
)  # fmt: skip
def test_simulate_writes_one_flight_as_a_tlog_and_another_format(
    tmp_path, fmt, flag, rows, common, tolerances, wind_from_tol_deg
):
    r = mavframes(
        "simulate", "--tlog", tmp_path / "s.tlog", flag, tmp_path / f"s.{fmt}",
        "--duration", "30", "--wind-speed", "6", "--wind-from", "200",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert f"s.{fmt}" in r.stdout and "s.tlog" in r.stdout
    tables = {}
    for ext in ("tlog", fmt):
        out = tmp_path / f"{ext}.parquet"
        r = mavframes("export", tmp_path / f"s.{ext}", "--out", out)
        assert r.returncode == 0, r.stderr
        tables[ext] = pq.read_table(out).to_pydict()
    t, o = tables["tlog"], tables[fmt]
    assert len(t["alpha_deg"]) == 300 and len(o["alpha_deg"]) == rows  # ATTITUDE at 10 Hz
    ms_t, ms_o = (np.rint(np.asarray(x["time_boot_s"]) * 1000).astype(int) for x in (t, o))
    both, it, io = np.intersect1d(ms_t, ms_o, return_indices=True)
    assert len(both) == common
    for col, tol in tolerances.items():
        x, y = np.asarray(t[col])[it], np.asarray(o[col])[io]
        np.testing.assert_allclose(y, x, atol=tol, err_msg=col)
    np.testing.assert_allclose(np.asarray(o["wind_from_deg"]), 200.0, atol=wind_from_tol_deg)
