"""``mavframes batch`` through its entry point: the dataset equals the per-log exports, it reads as
one table with pyarrow.dataset, pandas, DuckDB and Dask, bad logs land in the errors, reruns add
nothing, and a killed batch goes on where it stopped."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pandas as pd
import pyarrow.dataset as pads
import pyarrow.parquet as pq
import pytest

from mavframes.fleet import FLIGHT_COLUMNS
from mavframes.fleet.work import read_log
from mavframes.sim import SimConfig, write_tlog
from mavframes.sinks.export import to_table

from support.cli import mavframes
from support.fleet import (
    BROKEN_FRAMES,
    IGNORED,
    NOT_LOGS,
    PITOT_BLOCKED_S,
    files_under,
    mavframes_batch,
)

KEYS = ["sysid", "compid", "time_unix_s"]


def rows_dataset(root):
    return pads.dataset(root / "rows", partitioning="hive")


def dataset_rows(root, log_id: str) -> pd.DataFrame:
    """The rows of one log in the dataset, in the export's column order, sorted stably."""
    t = rows_dataset(root).to_table(filter=pads.field("log_id") == log_id).to_pandas()
    return t.sort_values(KEYS, kind="stable").reset_index(drop=True)


def export_rows(path) -> pd.DataFrame:
    flight, _ = read_log(str(path), _config())
    t = to_table(flight.vehicles, flight.modes()).to_pandas()
    return t.sort_values(KEYS, kind="stable").reset_index(drop=True)


def _config():
    from mavframes.config import Config

    return Config()


def flights(root) -> pd.DataFrame:
    return pq.read_table(root / "flights.parquet").to_pandas()


def errors(root) -> pd.DataFrame:
    return pq.read_table(root / "errors.parquet").to_pandas()


def test_every_log_is_in_the_dataset_exactly_as_its_export(
    local_batch, fleet_logs, tlog_dir, other_formats
):
    root, _ = local_batch
    f = flights(root)
    paths = sorted(set(f["log_path"]))
    sim = [p for p in paths if p.startswith(str(fleet_logs))]
    real = [p for p in paths if p.startswith(str(tlog_dir))]
    assert len(sim) == 5 and len(real) == len(list(tlog_dir.glob("*.tlog")))
    formats = f.set_index("log_path")["log_format"]
    assert [formats[str(p)] for p in other_formats] == ["dataflash", "ulog"]
    for path in paths:
        (log_id,) = set(f.loc[f["log_path"] == path, "log_id"])
        got = dataset_rows(root, log_id)
        want = export_rows(path)
        assert (got["log_path"] == path).all()
        assert (
            got["date"].tolist()
            == pd.to_datetime(want["time_unix_s"], unit="s").dt.strftime("%Y-%m-%d").tolist()
        )
        got = got[list(want.columns)].astype({"sysid": want["sysid"].dtype})
        pd.testing.assert_frame_equal(got, want, check_exact=True)
    # one vehicle row per vehicle, with its row count
    n = f.groupby("log_id")["rows"].sum()
    counts = rows_dataset(root).to_table(columns=["log_id"]).to_pandas()["log_id"].value_counts()
    assert n.sort_index().tolist() == counts.sort_index().tolist()


def test_the_export_command_writes_the_same_rows(local_batch, fleet_logs, tmp_path):
    root, _ = local_batch
    path = fleet_logs / "nested" / "deeper" / "pair.tlog"
    done = mavframes("export", path, "--out", tmp_path / "pair.parquet")
    assert done.returncode == 0, done.stderr
    want = pq.read_table(tmp_path / "pair.parquet").to_pandas()
    want = want.sort_values(KEYS, kind="stable").reset_index(drop=True)
    f = flights(root)
    (log_id,) = set(f.loc[f["log_path"] == str(path), "log_id"])
    got = dataset_rows(root, log_id)
    assert sorted(set(got["sysid"])) == [2, 3]
    got = got[list(want.columns)].astype({"sysid": want["sysid"].dtype})
    pd.testing.assert_frame_equal(got, want, check_exact=True)


def test_the_rows_read_as_one_table_in_duckdb_dask_and_pandas(local_batch):
    import dask.dataframe as dd
    import duckdb

    root, _ = local_batch
    reference = rows_dataset(root).to_table(columns=["log_id", "sysid", "alpha_deg"]).to_pandas()
    per_sysid = reference.groupby("sysid", observed=True).size().sort_index()
    con = duckdb.connect()
    got = con.sql(
        f"select sysid, count(*) n from read_parquet('{root}/rows/**/*.parquet',"
        " hive_partitioning = true) group by sysid order by sysid"
    ).df()
    assert got["sysid"].tolist() == per_sysid.index.astype(int).tolist()
    assert got["n"].tolist() == per_sysid.tolist()
    # one aircraft reads alone: DuckDB prunes to its folder
    one = con.sql(
        f"select count(*) n from read_parquet('{root}/rows/sysid=7/**/*.parquet',"
        " hive_partitioning = true)"
    ).df()["n"][0]
    assert one == per_sysid.loc[7] == 900
    ddf = dd.read_parquet(str(root / "rows"))
    assert len(ddf) == len(reference)
    assert np.isclose(ddf["alpha_deg"].sum().compute(), reference["alpha_deg"].sum())
    pdf = pd.read_parquet(root / "rows")
    assert len(pdf) == len(reference) and "date" in pdf.columns and "log_id" in pdf.columns
    # one day reads alone (the simulator flies on 2024-06-01)
    day = pads.dataset(root / "rows", partitioning="hive").to_table(
        filter=pads.field("date") == "2024-06-01"
    )
    f = flights(root)
    assert day.num_rows == f.loc[f["start_time"].dt.date.astype(str) == "2024-06-01", "rows"].sum()
    assert day.num_rows == 600 + 600 + 900 + 1050 + 1200  # the five simulated flights


def test_flights_hold_identity_wind_flags_and_damage(local_batch, fleet_logs, damaged_real):
    root, _ = local_batch
    f = flights(root).set_index("log_path")
    assert list(flights(root).columns) == [c for c, _, _ in FLIGHT_COLUMNS]
    cross = f.loc[str(fleet_logs / "nested" / "cross.tlog")]
    # simulated wind 8 m/s from 300 deg: toward 120 deg, (-4, +6.93) m/s NED
    assert cross["sysid"] == 7 and cross["vehicle_type"] == "FIXED_WING"
    assert abs(cross["wind_mean_n_mps"] - 8 * np.cos(np.deg2rad(120))) < 0.05
    assert abs(cross["wind_mean_e_mps"] - 8 * np.sin(np.deg2rad(120))) < 0.05
    assert abs(cross["wind_mean_from_deg"] - 300.0) < 0.5 and abs(cross["wind_max_mps"] - 8) < 0.1
    assert abs(cross["duration_s"] - 89.9) < 0.01  # 900 samples at 10 Hz
    assert str(cross["start_time"]) == "2024-06-01 12:01:30.001000+00:00"  # boot + 90 s
    pitot = f.loc[str(fleet_logs / "pitot.tlog")]
    lo, hi = PITOT_BLOCKED_S
    assert pitot["flag_dead_pitot_spans"] == 1
    assert abs(pitot["flag_dead_pitot_s"] - (hi - lo)) < 0.6
    assert cross["flag_dead_pitot_spans"] == 0 and cross["flag_dead_pitot_s"] == 0.0
    calm = f.loc[str(fleet_logs / "calm.tlog")]
    broken = f.loc[str(fleet_logs / "nested" / "calm_damaged.tlog")]
    assert calm["bad_crc"] == 0 and broken["bad_crc"] == len(BROKEN_FRAMES)
    assert broken["records_kept"] == calm["records_kept"] - len(BROKEN_FRAMES)
    # all three were sent by sysid 1 (null while the reader does not tell senders apart)
    assert pd.isna(broken["sender_damaged"]) or broken["sender_damaged"] == len(BROKEN_FRAMES)
    real = f[f.index.str.endswith("ap_plane45_sitl_arspd.tlog")].iloc[0]
    real_broken = f.loc[str(damaged_real / "arspd_broken.tlog")]
    assert real_broken["bad_crc"] == real["bad_crc"] + len(BROKEN_FRAMES)
    cut = f.loc[str(damaged_real / "arspd_cut.tlog")]
    assert cut["truncated_bytes"] > 0 and cut["records_kept"] == real["records_kept"] - 1
    # the two vehicles of one log: two rows, the same log_id
    pair = f.loc[str(fleet_logs / "nested" / "deeper" / "pair.tlog")]
    assert sorted(pair["sysid"]) == [2, 3] and pair["log_id"].nunique() == 1
    assert pair["rows"].tolist() == [600, 450]
    # the flight's story: airborne the whole simulated flight (at 100 m), the distance its
    # ground velocity integrates to; the firmware the manifest names for a real log
    rows = dataset_rows(root, cross["log_id"])
    dt = np.diff(rows["time_boot_s"])
    v_h = np.hypot(rows["vn_mps"], rows["ve_mps"]).to_numpy()
    assert abs(cross["airborne_s"] - 89.9) < 0.5
    assert abs(cross["distance_m"] / np.sum(0.5 * (v_h[1:] + v_h[:-1]) * dt) - 1) < 0.01
    assert pd.isna(cross["firmware"])  # the simulator names none
    assert real["firmware"].startswith("ArduPlane 4.5")
    # the airspeed calibration: the simulator's airspeed is true (k = 1); where the log has
    # ARSPD_RATIO and k is well off 1, the new ratio is the old one times k^2
    assert abs(cross["airspeed_scale"] - 1) < 3 * cross["airspeed_scale_sigma"]
    assert cross["airspeed_calibration"].startswith("airspeed scale k = ")
    suggested = f.dropna(subset=["airspeed_param_new"])
    assert len(suggested) and (suggested["airspeed_param"] == "ARSPD_RATIO").all()
    assert np.allclose(
        suggested["airspeed_param_new"],
        suggested["airspeed_param_old"] * suggested["airspeed_scale"] ** 2,
    )


def test_bad_logs_land_in_errors_and_other_files_are_ignored(local_batch, fleet_logs, tlog_dir):
    root, done = local_batch
    e = errors(root)
    assert sorted(e["log_path"]) == sorted(str(fleet_logs / n) for n in NOT_LOGS)
    assert (e["reason"].str.count("\n") == 0).all() and (e["reason"].str.len() > 20).all()
    assert set(e["error"]) == {"UnknownFormat"}
    assert e.set_index("log_path").loc[str(fleet_logs / "empty.tlog"), "reason"].find("empty") > 0
    ignored = [str(fleet_logs / n) for n in IGNORED]
    assert not set(ignored) & (set(flights(root)["log_path"]) | set(e["log_path"]))
    manifests = [p for p in tlog_dir.iterdir() if p.suffix != ".tlog"]  # MANIFEST.md
    assert f"ignored {len(IGNORED) + len(manifests)} files that are not logs" in done.stderr
    assert f"{len(NOT_LOGS)} errors" in done.stdout


def test_a_rerun_reads_nothing_and_changes_no_file(local_batch, inputs, fleet_logs, copy_of):
    root = copy_of(local_batch[0])
    before = files_under(root)
    again = mavframes_batch(*inputs, "--out", root, "--workers", 2)
    assert again.returncode == 0, again.stderr
    assert " 0 logs read" in again.stdout and "reading 0 logs" in again.stderr
    assert files_under(root) == before
    # the same bytes under another name, and a touched file: hashed, found, not read again
    extra = root.parent / "more"
    extra.mkdir()
    shutil.copy(fleet_logs / "calm.tlog", extra / "calm_copy.tlog")
    os.utime(fleet_logs / "nested" / "cross.tlog")
    third = mavframes_batch(fleet_logs, extra, "--out", root, "--workers", 1)
    assert third.returncode == 0, third.stderr
    assert " 0 logs read" in third.stdout
    assert "reading 2 logs" in third.stderr
    assert len(flights(root)) == len(pq.read_table(local_batch[0] / "flights.parquet"))


def test_a_killed_batch_goes_on_where_it_stopped(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    for i, name in enumerate(("a", "b", "d", "e")):
        cfg = SimConfig(duration_s=30.0, wind_speed_mps=3.0 + i, sysid=1 + i)
        write_tlog(logs / f"{name}.tlog", config=cfg, extra_streams=False)
    stall = logs / "c.tlog"
    os.mkfifo(stall)  # named explicitly, so it is read: its worker waits for a writer forever
    out = tmp_path / "fleet"
    args = [sys.executable, "-m", "mavframes", "batch", logs, stall, "--out", out]
    proc = subprocess.Popen(
        [*map(str, args), "--workers", "1"],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
        start_new_session=True,
    )
    done = []
    try:
        for line in proc.stderr:
            if line.startswith("done "):
                done.append(line)
            if len(done) == 2:  # a and b are committed, c holds the one worker
                break
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    assert len(done) == 2
    assert not (out / "flights.parquet").exists()  # the run never finished
    committed = sorted(p.name for p in (out / "_state" / "logs").iterdir())
    assert len(committed) == 2
    on_disk = rows_dataset(out).to_table(columns=["log_id"]).to_pandas()["log_id"]
    assert sorted(set(on_disk)) == sorted(n.split(".")[0] for n in committed)
    stall.unlink()
    resumed = mavframes_batch(logs, "--out", out, "--workers", "1")
    assert resumed.returncode == 0, resumed.stderr
    assert " 2 logs read, 2 already there, 0 errors" in resumed.stdout
    assert not any((out / "_tmp").iterdir())
    fresh = mavframes_batch(logs, "--out", tmp_path / "fresh", "--workers", "2")
    assert fresh.returncode == 0, fresh.stderr
    pd.testing.assert_frame_equal(flights(out), flights(tmp_path / "fresh"))
    for log_id in flights(out)["log_id"]:
        pd.testing.assert_frame_equal(
            dataset_rows(out, log_id), dataset_rows(tmp_path / "fresh", log_id)
        )


def test_bad_arguments_are_one_line_and_exit_2(tmp_path, fleet_logs):
    for args, says in (
        ([tmp_path / "missing"], "no such file or folder"),
        ([str(tmp_path / "*.tlog")], "no file matches"),
        ([fleet_logs, "--workers", "0"], "--workers must be at least 1"),
    ):
        done = mavframes_batch(*args, "--out", tmp_path / "out")
        assert done.returncode == 2 and says in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "thesis.pdf").write_text("x")
    done = mavframes_batch(fleet_logs / "calm.tlog", "--out", tmp_path / "busy")
    assert done.returncode == 2 and "not a mavframes batch dataset" in done.stderr


def test_a_dataset_keeps_its_settings(tmp_path, fleet_logs):
    out = tmp_path / "fleet"
    assert mavframes_batch(fleet_logs / "calm.tlog", "--out", out).returncode == 0
    cfg = tmp_path / "other.toml"
    cfg.write_text("[derive]\nmin_airspeed_mps = 7.0\n")
    done = mavframes_batch(fleet_logs / "calm.tlog", "--out", out, "--config", cfg)
    assert done.returncode == 2 and "made with other settings" in done.stderr
    looks = tmp_path / "looks.toml"  # the scene's looks do not change a number
    looks.write_text("[view]\nspan_m = 3.0\n")
    assert (
        mavframes_batch(fleet_logs / "calm.tlog", "--out", out, "--config", looks).returncode == 0
    )


@pytest.mark.parametrize("pattern", ["**/*.tlog", "nested/*"])
def test_glob_patterns_filter_like_folders(tmp_path, fleet_logs, pattern):
    from mavframes.fleet.discover import find_logs

    found = find_logs([str(fleet_logs / pattern)])
    names = {os.path.relpath(p, fleet_logs) for p in found.logs}
    if pattern == "**/*.tlog":
        assert names == {
            "calm.tlog", "pitot.tlog", "empty.tlog", "random.tlog", "nested/cross.tlog",
            "nested/calm_damaged.tlog", "nested/deeper/pair.tlog",
        }  # fmt: skip
    else:  # the folder nested/deeper is searched; text.bin is named like a log
        assert names == {
            "nested/cross.tlog", "nested/calm_damaged.tlog", "nested/text.bin",
            "nested/deeper/pair.tlog",
        }  # fmt: skip
        assert found.ignored == 1  # picture.png


def _reader_of(fifo, parent: int):
    """The process under ``parent`` that has ``fifo`` open."""
    import psutil

    for child in psutil.Process(parent).children(recursive=True):
        fds = f"/proc/{child.pid}/fd"
        try:
            if any(os.path.realpath(os.path.join(fds, fd)) == str(fifo) for fd in os.listdir(fds)):
                return child
        except OSError:
            continue
    raise AssertionError("no worker has the log open")


def test_a_worker_that_dies_sends_only_its_own_log_to_errors(tmp_path):
    import threading

    logs = tmp_path / "logs"
    logs.mkdir()
    for name, wind in (("a", 3.0), ("d", 4.0)):
        cfg = SimConfig(duration_s=20.0, wind_speed_mps=wind)
        write_tlog(logs / f"{name}.tlog", config=cfg, extra_streams=False)
    fifo = logs / "c.tlog"
    os.mkfifo(fifo)  # its reader blocks until it is opened for writing: then it is killed
    out = tmp_path / "fleet"
    cmd = [sys.executable, "-m", "mavframes", "batch", logs, fifo, "--out", out, "--workers", "1"]
    proc = subprocess.Popen(
        list(map(str, cmd)), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    guard = threading.Timer(300, lambda: os.killpg(proc.pid, signal.SIGKILL))  # only if stuck
    guard.start()
    try:
        for _ in range(2):  # the pool's worker, then the worker that reads it again alone
            with open(fifo, "wb"):  # returns once a worker has opened it to read
                reader = _reader_of(fifo, proc.pid)
                reader.kill()
                reader.wait()  # gone, and the log closed, before the next reader is waited for
        stdout, stderr = proc.communicate()
    finally:
        guard.cancel()
    assert proc.returncode == 0, stderr
    assert " 2 logs read, 0 already there, 1 errors" in stdout
    (reason,) = errors(out)["reason"]
    assert "died" in reason and sorted(flights(out)["log_path"]) == [
        str(logs / "a.tlog"), str(logs / "d.tlog")
    ]  # fmt: skip


def test_the_fleet_package_does_not_import_dask():
    code = "import sys, mavframes.fleet; print(sorted({'dask', 'distributed'} & set(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stderr


def test_ctrl_c_keeps_what_was_committed_and_lists_it(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    for i in range(4):
        cfg = SimConfig(duration_s=20.0, wind_speed_mps=2.0 + i)
        write_tlog(logs / f"f{i}.tlog", config=cfg, extra_streams=False)
    out = tmp_path / "fleet"
    cmd = [sys.executable, "-m", "mavframes", "batch", logs, "--out", out, "--workers", "1"]
    proc = subprocess.Popen(
        list(map(str, cmd)), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    for line in proc.stderr:
        if line.startswith("done "):
            proc.send_signal(signal.SIGINT)
            break
    _, stderr = proc.communicate()
    assert proc.returncode == 130 and "interrupted" in stderr
    parts = list((out / "_state" / "logs").glob("*.flights.parquet"))
    assert 1 <= len(parts) and len(flights(out)) == len(parts)  # the list matches what is there
