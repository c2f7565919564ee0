"""replay, export, info, simulate, demo: outputs, exit statuses, every flag on and off."""

from __future__ import annotations

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from mavframes.ingest.logs.tlog import decode_tlog
from mavframes.sim import Flight

from support.cli import SIM, export_angle_errors_deg, mavframes
from support.rrd import Recording

BODY = "/world/sys1_comp1/vehicle/v1/v2/body"

#: The export's leading columns as the README documents them (written out here on purpose).
EXPORT_COLUMNS = [
    "time_unix_s", "time_boot_s", "sysid", "compid", "roll_deg", "pitch_deg", "yaw_deg",
    "vn_mps", "ve_mps", "vd_mps", "groundspeed_mps", "wind_n_mps", "wind_e_mps", "wind_d_mps",
    "wind_speed_mps", "wind_from_deg", "wind_source", "u_mps", "v_mps", "w_mps", "ur_mps",
    "vr_mps", "wr_mps", "airspeed_mps", "airspeed_reported_mps", "alpha_deg", "beta_deg",
    "course_deg", "crab_deg", "flight_path_deg", "air_flight_path_deg", "aoa_autopilot_deg",
    "ssa_autopilot_deg",
]  # fmt: skip


def _one_line_error(r) -> str:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


@pytest.mark.parametrize(
    "command", ["live", "replay", "export", "info", "batch", "simulate", "demo"]
)
def test_every_command_has_help_with_an_example(command):
    """Each command's own help (its module is loaded only when it is asked for)."""
    r = mavframes(command, "--help")
    assert r.returncode == 0
    assert f"Usage: mavframes {command} [OPTIONS]" in r.stdout
    assert "Example" in r.stdout and f"mavframes {command}" in r.stdout


def test_replay_without_a_sink_writes_the_tlog_name_rrd_here(sim_log, tmp_path):
    path, res = sim_log
    r = mavframes("replay", path, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rrd = tmp_path / "flight.rrd"
    assert rrd.is_file() and f"wrote {rrd}" in r.stdout and "rerun" in r.stdout
    assert "alpha/beta defined on 100%" in r.stdout  # the summary
    rec = Recording(rrd)
    assert len(rec.column(BODY, "Transform3D:quaternion")) == res.counts[1]["ATTITUDE"]


def test_replay_to_a_named_rrd_and_at_a_paced_speed(sim_log, tmp_path):
    path, res = sim_log
    r = mavframes("replay", path, "--rrd", tmp_path / "named.rrd", cwd=tmp_path)
    assert r.returncode == 0 and (tmp_path / "named.rrd").is_file()
    assert not (tmp_path / "flight.rrd").exists()
    # --speed 40: 120 s of flight take about 3 s, through the live path.
    import time

    t0 = time.monotonic()
    r = mavframes("replay", path, "--speed", "40", "--rrd", tmp_path / "paced.rrd")
    wall = time.monotonic() - t0
    assert r.returncode == 0, r.stderr
    assert wall > 120.0 / 40.0
    paced = Recording(tmp_path / "paced.rrd", footer=False).column(BODY, "Transform3D:quaternion")
    fast = Recording(tmp_path / "named.rrd").column(BODY, "Transform3D:quaternion")
    assert len(paced) == len(fast) == res.counts[1]["ATTITUDE"]
    np.testing.assert_array_equal(paced.boot_time_ns, fast.boot_time_ns)
    np.testing.assert_allclose(np.array(paced.cells), np.array(fast.cells), atol=1e-6)
    # a replay's .rrd is closed with rerun's footer; the live path's (a run of unknown length,
    # whose footer index would grow in memory) is not
    with pytest.warns(Warning, match="no footer"), pytest.raises(Exception, match="(?i)footer"):
        Recording(tmp_path / "paced.rrd")


def test_bad_tlogs_are_one_line_errors_with_status_2(tmp_path):
    assert "no such file" in _one_line_error(mavframes("replay", tmp_path / "missing.tlog"))
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    assert "empty" in _one_line_error(mavframes("info", empty)).lower()
    text = tmp_path / "notes.tlog"
    text.write_text("this is a flight report, not a telemetry log\n" * 20)
    msg = _one_line_error(mavframes("export", text, "--out", tmp_path / "x.parquet"))
    assert "offset" in msg
    assert not (tmp_path / "x.parquet").exists()
    assert "--speed" in _one_line_error(mavframes("replay", text, "--speed", "0"))


def test_export_has_the_columns_and_the_simulators_truth(sim_log, tmp_path):
    path, res = sim_log
    out = tmp_path / "flight.parquet"
    r = mavframes("export", path, "--out", out)
    assert r.returncode == 0, r.stderr
    table = pq.read_table(out)
    assert table.column_names[: len(EXPORT_COLUMNS)] == EXPORT_COLUMNS
    assert "airspeed_tas_mps" in table.column_names and "undefined" in table.column_names
    t = table.to_pydict()
    truth = Flight(SIM).truth(np.asarray(t["time_boot_s"]) - SIM.boot_offset_s)
    assert len(t["time_boot_s"]) == res.counts[1]["ATTITUDE"]
    for col, err in export_angle_errors_deg(t, truth).items():
        assert err < 0.01, col
    np.testing.assert_allclose(t["airspeed_mps"], truth.airspeed, atol=0.005)
    np.testing.assert_allclose(t["airspeed_tas_mps"], truth.airspeed, atol=0.01)
    np.testing.assert_allclose(
        np.stack([t["wind_n_mps"], t["wind_e_mps"], t["wind_d_mps"]], axis=1),
        truth.wind_ned,
        atol=0.005,
    )
    # Documented ranges, and the wind from 300 deg blows toward 120 deg (east and south).
    for col in ("yaw_deg", "course_deg", "wind_from_deg"):
        assert 0.0 <= np.min(t[col]) and np.max(t[col]) < 360.0, col
    assert -180.0 < np.min(t["crab_deg"]) and np.max(t["crab_deg"]) <= 180.0
    assert np.all(np.asarray(t["wind_e_mps"]) > 0) and np.all(np.asarray(t["wind_n_mps"]) < 0)
    assert set(t["wind_source"]) == {"WIND"}
    # The cross-checks: the simulator's AOA_SSA is its truth, and the triangle closes.
    assert np.nanmax(np.abs(t["alpha_minus_aoa_deg"])) < 0.01
    assert np.nanmax(np.abs(t["beta_minus_ssa_deg"])) < 0.01
    assert np.nanmax(np.abs(t["airspeed_residual_mps"])) < 0.02
    # The independent wind estimate (replay: smoothed), and its quality figures: the error is
    # within 3 of its own sigmas on nearly every row.
    mode = np.asarray(t["wind_estimate_mode"])
    assert set(mode) <= {"none", "smoothed", "coasting"} and (mode == "smoothed").mean() > 0.5
    est = np.stack([t["wind_estimate_n_mps"], t["wind_estimate_e_mps"]], axis=1)
    sig = np.stack([t["wind_estimate_sigma_n_mps"], t["wind_estimate_sigma_e_mps"]], axis=1)
    used = mode != "none"
    err = np.abs(est - truth.wind_ned[:, :2])[used]
    assert np.median(np.linalg.norm(err, axis=1)) < 0.5
    assert np.mean(err <= 3.0 * sig[used]) > 0.95
    assert "wind_estimate_heading_spread_deg" not in table.column_names  # a retired estimator's
    # The same table as CSV.
    csv = tmp_path / "flight.csv"
    assert mavframes("export", path, "--out", csv).returncode == 0
    c = pacsv.read_csv(csv)
    assert c.column_names == table.column_names and c.num_rows == table.num_rows
    # (CSV: microdegrees, see sinks.export.CSV_DECIMALS)
    np.testing.assert_allclose(
        c["alpha_deg"].to_numpy(), table["alpha_deg"].to_numpy(), rtol=0, atol=5e-7
    )
    # A file name that is neither.
    assert "parquet" in _one_line_error(mavframes("export", path, "--out", tmp_path / "x.xlsx"))


def test_wind_source_flag_switches_between_the_message_and_the_estimate(sim_log, tmp_path):
    path, _ = sim_log
    out = tmp_path / "estimate.parquet"
    assert mavframes("export", path, "--out", out, "--wind-source", "estimate").returncode == 0
    sources = set(pq.read_table(out).column("wind_source").to_pylist())
    assert "WIND" not in sources and sources <= {"estimate", "none"}
    assert "estimate" in sources
    out = tmp_path / "none.parquet"
    assert mavframes("export", path, "--out", out, "--wind-source", "none").returncode == 0
    t = pq.read_table(out)
    assert set(t.column("wind_source").to_pylist()) == {"none"}
    assert np.isnan(t.column("alpha_deg").to_numpy()).all()  # no wind: no air data
    assert "NO_WIND" in t.column("undefined")[0].as_py()
    assert "--wind-source" in _one_line_error(mavframes("info", path, "--wind-source", "gusty"))


def test_config_file_is_read_and_unknown_keys_are_named(sim_log, tmp_path):
    path, _ = sim_log
    cfg = tmp_path / "strict.toml"
    cfg.write_text("[derive]\nmin_airspeed_mps = 30.0\n")  # above the flight's 22 m/s
    out = tmp_path / "strict.parquet"
    assert mavframes("export", path, "--out", out, "--config", cfg).returncode == 0
    assert np.isnan(pq.read_table(out).column("alpha_deg").to_numpy()).all()
    bad = tmp_path / "bad.toml"
    bad.write_text("[derive]\nmin_airspeed = 3.0\n")
    assert "derive.min_airspeed" in _one_line_error(mavframes("info", path, "--config", bad))


def test_info_on_a_submarine_with_corrupt_frames(shared_tlog):
    path = shared_tlog("real_sub_badframes.tlog")
    r = mavframes("info", path, env={"COLUMNS": "200"})
    assert r.returncode == 0, r.stderr
    stats = decode_tlog(path).stats
    assert f"{stats.bad_crc} bad CRC" in r.stdout and stats.bad_crc > 1000
    assert "SUBMARINE does not fly" in r.stdout
    assert "ground station (ignored)" in r.stdout  # its GCS's own traffic
    assert "ATTITUDE" in r.stdout and "VFR_HUD" in r.stdout


def test_info_names_the_sources_of_a_plane(shared_tlog):
    r = mavframes("info", shared_tlog("ap_plane47_sitl_wind8_from270.tlog"), env={"COLUMNS": "200"})
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "FIXED_WING" in out and "ARDUPILOTMEGA" in out
    assert "VFR_HUD (EAS)" in out and "SCALED_PRESSURE density" in out
    assert "AOA_SSA" in out and "alpha - AOA" in out
    assert "estimated wind vs the autopilot's" in out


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
    assert "plan" in _one_line_error(mavframes("simulate", "--tlog", tlog, "--plan", "loops"))
    assert "udpin" in _one_line_error(mavframes("simulate", "--out", "bogus:1:2"))


def test_demo_writes_demo_rrd_and_says_how_to_open_it(tmp_path):
    r = mavframes("demo", "--duration", "60", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rrd = tmp_path / "demo.rrd"
    assert rrd.is_file() and f"rerun {rrd}" in r.stdout
    assert len(Recording(rrd).column(BODY, "Transform3D:quaternion")) == 600
