"""``export``: the columns with their units, the simulator's truth, the wind source, the mode
column, CSV and Parquet, several logs into a folder, and logs of every format."""

from __future__ import annotations

import csv
import re
import shutil

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from mavframes.sim import Flight
from mavframes.sinks.export import COLUMNS

from support.cli import SIM, export_angle_errors_deg, mavframes, one_line_error, shared_file_log
from support.modes import MODE_LOG_T0_US, mode_log, three_modes

#: The export's leading columns as the README documents them (written out here on purpose).
EXPORT_COLUMNS = [
    "time_unix_s", "time_boot_s", "sysid", "compid", "roll_deg", "pitch_deg", "yaw_deg",
    "vn_mps", "ve_mps", "vd_mps", "groundspeed_mps", "wind_n_mps", "wind_e_mps", "wind_d_mps",
    "wind_speed_mps", "wind_from_deg", "wind_source", "u_mps", "v_mps", "w_mps", "ur_mps",
    "vr_mps", "wr_mps", "airspeed_mps", "airspeed_reported_mps", "alpha_deg", "beta_deg",
    "course_deg", "crab_deg", "flight_path_deg", "air_flight_path_deg", "aoa_autopilot_deg",
    "ssa_autopilot_deg",
]  # fmt: skip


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
    assert "parquet" in one_line_error(mavframes("export", path, "--out", tmp_path / "x.xlsx"))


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
    assert "--wind-source" in one_line_error(mavframes("info", path, "--wind-source", "gusty"))


def _wind_covariance_and_angles(t: dict) -> None:
    assert set(t["wind_source"]) == {"WIND_COV"}
    assert np.isfinite(np.asarray(t["alpha_deg"], dtype=float)).sum() > 300


def _no_angles(t: dict) -> None:
    assert np.isnan(np.asarray(t["alpha_deg"], dtype=float)).all()


@pytest.mark.parametrize(
    ("fmt", "rows", "check"),
    [
        pytest.param("bin", 654, _wind_covariance_and_angles, id="bin"),  # one row per ATT
        pytest.param("ulg", 1298, _no_angles, id="ulg"),  # a bench log: never flying
    ],
)
def test_export_of_a_real_log(fmt, rows, check, tmp_path):
    r = mavframes("export", shared_file_log(fmt), "--out", tmp_path / "p.parquet")
    assert r.returncode == 0, r.stderr
    t = pq.read_table(tmp_path / "p.parquet").to_pydict()
    assert len(t["time_boot_s"]) == rows
    check(t)


def test_export_of_several_logs_is_a_folder_of_tables_named_after_them(tmp_path, sim_log):
    a, _ = sim_log
    b = mode_log(tmp_path / "b.tlog", three_modes)
    r = mavframes("export", a, b, "--out", tmp_path / "tables")
    assert r.returncode == 0, r.stderr
    files = sorted(p.name for p in (tmp_path / "tables").iterdir())
    assert files == ["b.tlog.parquet", "flight.tlog.parquet"]
    one = tmp_path / "one.parquet"
    assert mavframes("export", a, "--out", one).returncode == 0
    got, alone = pq.read_table(tmp_path / "tables" / "flight.tlog.parquet"), pq.read_table(one)
    assert got.schema.equals(alone.schema) and got.num_rows == alone.num_rows
    for name in got.column_names:  # value by value, NaN equal to NaN (Table.equals is not)
        x = got.column(name).to_numpy(zero_copy_only=False)
        y = alone.column(name).to_numpy(zero_copy_only=False)
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            assert x.tolist() == y.tolist(), name
    r = mavframes("export", a, b, "--out", tmp_path / "csv", "--format", "csv")
    assert r.returncode == 0 and (tmp_path / "csv" / "b.tlog.csv").is_file()
    (tmp_path / "file.parquet").write_bytes(b"")
    r = mavframes("export", a, b, "--out", tmp_path / "file.parquet")
    assert r.returncode == 2 and "--out is a folder" in r.stderr
    twin = tmp_path / "twin"
    twin.mkdir()
    shutil.copy(b, twin / "b.tlog")
    r = mavframes("export", b, twin / "b.tlog", "--out", tmp_path / "t2")
    assert r.returncode == 2 and "two inputs are named b.tlog" in r.stderr


def test_export_mode_column_follows_the_heartbeats(tmp_path):
    path = mode_log(tmp_path / "modes.tlog", three_modes)
    out = tmp_path / "modes.parquet"
    r = mavframes("export", path, "--out", out)
    assert r.returncode == 0, r.stderr
    t = pq.read_table(out)
    assert tuple(t.column_names[: len(COLUMNS)]) == COLUMNS  # existing columns unchanged
    assert t.column_names[-1] == "mode"
    rel = t.column("time_unix_s").to_numpy() - MODE_LOG_T0_US * 1e-6
    heartbeat_t = np.floor(rel + 1e-9)  # the mode holds from the heartbeat that announced it
    want = [three_modes(x) for x in heartbeat_t]
    assert t.column("mode").to_pylist() == want
    assert set(want) == {"MANUAL", "AUTO", "RTL"}


def test_export_units_and_the_same_table_in_csv_and_parquet(sim_log, tmp_path):
    path, _ = sim_log
    pq_path, csv_path = tmp_path / "t.parquet", tmp_path / "t.csv"
    assert mavframes("export", path, "--out", pq_path).returncode == 0
    assert mavframes("export", path, "--out", csv_path).returncode == 0
    schema = pq.read_schema(pq_path)
    meta = {f.name: {k.decode(): v.decode() for k, v in (f.metadata or {}).items()} for f in schema}
    assert meta["alpha_deg"] == {"unit": "deg", "frame": "body"}
    assert meta["airspeed_mps"]["unit"] == "m/s"
    assert meta["time_boot_s"] == {"unit": "s"}
    assert meta["vn_mps"] == {"unit": "m/s", "frame": "NED"}
    assert meta["wind_n_mps"]["frame"] == "NED" and meta["u_mps"]["frame"] == "body"
    assert meta["sysid"] == {}
    from mavframes.sinks.registry import OUTPUT_COLUMNS

    for c in OUTPUT_COLUMNS:  # every column says what the registry says
        assert meta[c.name].get("unit", "") == c.unit and meta[c.name].get("frame", "") == c.frame
    # `undefined`: the same words in both, with a word (not an empty field) where nothing is.
    p = pq.read_table(pq_path)
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    undefined = [r["undefined"] for r in rows]
    assert undefined == p["undefined"].to_pylist()
    assert "" not in undefined and "none" in undefined
    assert pacsv.read_csv(csv_path)["undefined"].to_pylist() == undefined
    # CSV numbers: at most 6 decimals (never the 17 digits of a binary double's full repr).
    number = re.compile(r"^-?\d+(\.(\d+))?(e-?\d+)?$")
    for r in rows[:: max(len(rows) // 50, 1)]:
        for v in r.values():
            m = number.match(v)
            if m and m.group(2):
                assert len(m.group(2)) <= 6, v
    np.testing.assert_allclose(
        [float(r["time_unix_s"]) for r in rows], p["time_unix_s"].to_numpy(), rtol=0, atol=5e-7
    )


#: Columns every format derives from float32 inputs: held to float32 precision (ten ulps of
#: their magnitudes, as the pairwise .bin / .ulg tests explain), in degrees or m/s.
THREE_WAY = {
    "roll_deg": 5e-5, "pitch_deg": 5e-5, "yaw_deg": 5e-5, "vn_mps": 2e-5, "ve_mps": 2e-5,
    "vd_mps": 2e-5, "groundspeed_mps": 2e-5, "wind_n_mps": 2e-5, "wind_e_mps": 2e-5,
    "wind_speed_mps": 2e-5, "wind_from_deg": 1e-4, "u_mps": 2e-5, "v_mps": 2e-5, "w_mps": 2e-5,
    "ur_mps": 2e-5, "vr_mps": 2e-5, "wr_mps": 2e-5, "airspeed_mps": 2e-5, "alpha_deg": 1e-4,
    "beta_deg": 1e-4, "course_deg": 5e-5, "crab_deg": 5e-5, "flight_path_deg": 5e-5,
    "air_flight_path_deg": 1e-4, "theta_minus_alpha_deg": 1e-4,
}  # fmt: skip


def test_the_simulators_three_files_give_the_same_derived_table(tmp_path):
    """One simulated flight written as .tlog, .bin (records at the tlog's message times) and
    .ulg; ``export`` of the three in one command (each read by content) gives the same derived
    table to float32 precision."""
    from mavframes.sim import SimConfig, write_tlog
    from mavframes.sim.dataflash import tlog_rates, write_bin
    from mavframes.sim.ulog import write_ulog

    cfg = SimConfig(duration_s=90.0, wind_speed_mps=8.0, wind_from_deg=300.0)
    write_tlog(tmp_path / "f.tlog", config=cfg, extra_streams=False)
    write_bin(tmp_path / "f.bin", cfg, rates_hz=tlog_rates(cfg))
    write_ulog(tmp_path / "f.ulg", config=cfg)
    names = ("f.tlog", "f.bin", "f.ulg")
    r = mavframes("export", *(tmp_path / n for n in names), "--out", tmp_path / "t")
    assert r.returncode == 0, r.stderr
    tables = {n: pq.read_table(tmp_path / "t" / f"{n}.parquet") for n in names}
    ref = tables["f.tlog"]
    assert ref.num_rows == 900
    for n in names[1:]:
        other = tables[n]
        assert other.column_names == ref.column_names and other.num_rows == ref.num_rows, n
        np.testing.assert_allclose(
            other.column("time_boot_s").to_numpy(), ref.column("time_boot_s").to_numpy(),
            atol=1e-9,
        )  # fmt: skip
        for name, tol in THREE_WAY.items():
            x = ref.column(name).to_numpy().astype(np.float64)
            y = other.column(name).to_numpy().astype(np.float64)
            assert np.array_equal(np.isnan(x), np.isnan(y)), (n, name)
            diff = x - y
            if name in ("yaw_deg", "course_deg", "wind_from_deg"):
                diff = (diff + 180.0) % 360.0 - 180.0
            assert np.nanmax(np.abs(diff), initial=0.0) <= tol, (n, name, np.nanmax(diff))
