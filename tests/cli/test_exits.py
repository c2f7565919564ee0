"""How a command ends when stopped from outside (``mavframes.cli.exits``): the file commands on
SIGINT and SIGTERM (exit status 130 and 143, partial outputs removed or finalized), a closed
stdout (quiet, 0 or 141), and no blank line on stderr.

Each signal is sent to a real ``mavframes`` process once it has said it is at work on a long
log (a line on stdout or stderr), never after a sleep."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import psutil
import pyarrow.parquet as pq
import pytest

from mavframes.sim import SimConfig, write_tlog

from support.cli import mavframes, start
from support.rrd import Recording

SIGNALS = [pytest.param(signal.SIGINT, id="SIGINT"), pytest.param(signal.SIGTERM, id="SIGTERM")]


@pytest.fixture(scope="module")
def long_log(tmp_path_factory) -> Path:
    """A simulated hour (22 MB): reading it takes seconds, recording it a good part of one."""
    path = tmp_path_factory.mktemp("long") / "long.tlog"
    write_tlog(path, config=SimConfig(duration_s=3600.0, wind_speed_mps=8.0))
    return path


def _ended_by(proc, sig: int) -> tuple[str, str]:
    out, err = proc.finish()
    assert proc.returncode == 128 + sig, (proc.returncode, out, err)
    assert "Traceback" not in err, err
    return out, err


@pytest.mark.parametrize("sig", SIGNALS)
def test_info_ends_130_or_143_on_a_signal(sim_log, long_log, sig):
    short, _ = sim_log
    proc = start("info", short, long_log)
    proc.wait_for(f"{short.name}:", stdout=True)  # the first report is out: reading the long log
    proc.signal(sig)
    out, err = _ended_by(proc, sig)
    assert long_log.name not in out
    said = "interrupted" if sig == signal.SIGINT else "terminated"
    assert err.strip() == f"mavframes: {said}"


@pytest.mark.parametrize("sig", SIGNALS)
def test_export_ends_130_or_143_with_no_partial_table(sim_log, long_log, tmp_path, sig):
    short, _ = sim_log
    tables = tmp_path / "tables"
    proc = start("export", short, long_log, "--out", tables)
    proc.wait_for(f"wrote {tables / (short.name + '.parquet')}", stdout=True)
    proc.signal(sig)
    _ended_by(proc, sig)
    assert pq.read_table(tables / f"{short.name}.parquet").num_rows > 0  # complete, kept
    assert sorted(p.name for p in tables.iterdir()) == [f"{short.name}.parquet"]  # no temp


@pytest.mark.parametrize("sig", SIGNALS)
def test_replay_ends_130_or_143_with_the_recording_finalized(long_log, tmp_path, sig):
    rrd = tmp_path / "long.rrd"
    proc = start("replay", long_log, "--rrd", rrd)
    proc.wait_for("recording to")  # the log is read; the recording is being logged
    proc.signal(sig)
    out, _ = _ended_by(proc, sig)
    assert "wrote" not in out
    assert Recording(rrd, footer=True).entities  # closed with its footer: rerun reads it


@pytest.mark.parametrize("sig", SIGNALS)
def test_paced_replay_ends_130_or_143_with_no_partial_export(sim_log, tmp_path, sig):
    path, _ = sim_log
    rrd, table = tmp_path / "paced.rrd", tmp_path / "paced.parquet"
    proc = start("replay", path, "--speed", "1", "--rrd", rrd, "--export", table)
    proc.wait_for("receiving sys1_comp1")  # rows are flowing: the log is half played at most
    proc.signal(sig)
    _ended_by(proc, sig)
    assert Recording(rrd, footer=False).entities  # the live path's recording: no footer
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paced.rrd"]  # no table, no parts


@pytest.mark.parametrize("sig", SIGNALS)
def test_batch_ends_130_or_143_with_its_catalogues_written(sim_log, long_log, tmp_path, sig):
    short, _ = sim_log
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / short.name).symlink_to(short)
    (logs / long_log.name).symlink_to(long_log)
    fleet = tmp_path / "fleet"
    proc = start("batch", logs, "--out", fleet, "--workers", "1")
    proc.wait_for("reading 2 logs")
    workers = psutil.Process(proc.proc.pid).children(recursive=True)
    proc.signal(sig)
    _, err = _ended_by(proc, sig)
    assert "what was committed stays" in err
    for name in ("flights.parquet", "errors.parquet"):
        pq.read_table(fleet / name)  # written and readable
    assert not list((fleet / "_tmp").iterdir())
    assert not [w for w in workers if w.is_running() and w.status() != psutil.STATUS_ZOMBIE]


@pytest.mark.parametrize("args", [("info",), ("info", "--json")], ids=["text", "json"])
def test_a_closed_stdout_ends_quietly(sim_log, args):
    """``mavframes info LOG | head -1``: the reader goes after one line."""
    path, _ = sim_log
    proc = subprocess.Popen(
        [sys.executable, "-m", "mavframes", *args, str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        assert proc.stdout.readline()
        proc.stdout.close()
        err = proc.stderr.read()
        code = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert code in (0, 141) and err == b"", (code, err)


def test_no_command_writes_a_blank_line_on_stderr(sim_log, tmp_path):
    path, _ = sim_log
    runs = [
        ("info", path),
        ("info", path, "--json"),
        ("export", path, "--out", tmp_path / "t.parquet"),
        ("replay", path, "--rrd", tmp_path / "r.rrd"),
        ("batch", path, "--out", tmp_path / "fleet"),
        ("simulate", "--tlog", tmp_path / "s.tlog", "--duration", "5"),
    ]
    for args in runs:
        r = mavframes(*args)
        assert r.returncode == 0, (args, r.stderr)
        blank = [x for x in r.stderr.split("\n")[:-1] if not x.strip()]
        assert not blank, (args, r.stderr)
