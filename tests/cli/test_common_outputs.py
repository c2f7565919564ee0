"""Outputs are never destroyed: an output already there is refused without ``--overwrite``
before anything is opened, a symbolic link is replaced and never followed, and a write error of
the recording or of the export (disk full, file too large, read-only folder, no permission) is
one line and exit 2, with what was written before still readable and the other output kept."""

from __future__ import annotations

import os
import resource
import socket
import stat
import threading

import pyarrow.parquet as pq
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from support.cli import BODY, mavframes, start, unprivileged
from support.ports import free_udp_port
from support.rrd import Recording

OLD = b"an earlier flight's output, not to be lost"
QUAT = "Transform3D:quaternion"


def _old(path):
    path.write_bytes(OLD)
    return path


def _fails(r, says: str) -> str:
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("mavframes:")]
    assert len(lines) == 1 and says in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    return lines[0]


def _samples(stdout: str) -> int:
    """The attitude samples the summary counts (``..., N attitude samples``)."""
    return int(stdout.split(" attitude samples")[0].rsplit(",", 1)[1])


@pytest.mark.parametrize(
    "case", ["replay-rrd", "replay-export", "export", "export-folder", "simulate", "live", "demo"]
)
def test_an_output_already_there_is_refused_before_anything_is_opened(tmp_path, sim_log, case):
    log = sim_log[0]
    old = tmp_path / "old"
    fresh = tmp_path / "fresh.rrd"
    args = {
        "replay-rrd": ["replay", log, "--rrd", _old(old.with_suffix(".rrd"))],
        "replay-export": ["replay", log, "--rrd", fresh, "--export", _old(old.with_suffix(".csv"))],
        "export": ["export", log, "--out", _old(old.with_suffix(".parquet"))],
        "simulate": ["simulate", "--tlog", _old(old.with_suffix(".tlog")), "--duration", "5"],
        "live": ["live", f"udpin:127.0.0.1:{free_udp_port()}", "--rrd",
                 _old(old.with_suffix(".rrd"))],
        "demo": ["demo", "--rrd", _old(old.with_suffix(".rrd"))],
    }.get(case)  # fmt: skip
    if case == "export-folder":  # one of two tables is there: neither is written
        other = tmp_path / "other.tlog"
        other.symlink_to(log)
        (tmp_path / "tables").mkdir()
        _old(tmp_path / "tables" / "other.tlog.parquet")
        args = ["export", log, other, "--out", tmp_path / "tables"]
    line = _fails(mavframes(*args, cwd=tmp_path, timeout=90), "give --overwrite to replace it")
    assert "a file is already there" in line
    kept = [p for p in tmp_path.rglob("*") if p.is_file() and not p.is_symlink()]
    assert {p.read_bytes() for p in kept if p.suffix != ".toml"} == {OLD}  # nothing else made
    assert not fresh.exists()


def test_a_symbolic_link_is_refused_and_overwrite_replaces_the_link_not_its_target(
    tmp_path, sim_log
):
    log = sim_log[0]
    precious = _old(tmp_path / "precious.bin")
    rrd, table = tmp_path / "r.rrd", tmp_path / "t.parquet"
    rrd.symlink_to(precious)
    table.symlink_to(tmp_path / "nowhere.parquet")  # dangling: still something there
    line = _fails(mavframes("replay", log, "--rrd", rrd, "--export", table), "--overwrite")
    assert "symbolic link" in line
    _fails(mavframes("export", log, "--out", table), "symbolic link (to")

    r = mavframes("replay", log, "--rrd", rrd, "--export", table, "--overwrite")
    assert r.returncode == 0, r.stderr
    assert precious.read_bytes() == OLD  # the link's target is left as it was
    assert not rrd.is_symlink() and not table.is_symlink()
    assert not (tmp_path / "nowhere.parquet").exists()
    n = _samples(r.stdout)
    assert len(Recording(rrd).column(BODY, QUAT)) == n == pq.read_table(table).num_rows


def test_the_demo_run_twice_replaces_its_own_recording_and_says_so(tmp_path):
    first = mavframes("demo", "--duration", "20", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert "replacing" not in first.stderr
    again = mavframes("demo", "--duration", "20", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "replacing the demo.rrd of an earlier demo" in again.stderr
    rows = Recording(tmp_path / "demo.rrd").column(BODY, QUAT)
    assert len(rows) == _samples(again.stdout) >= 100  # one recording, not two appended
    # a file named with --rrd is the user's: the demo does not replace it either
    _fails(mavframes("demo", "--rrd", tmp_path / "demo.rrd", cwd=tmp_path), "--overwrite")


def test_a_full_disk_under_the_recording_keeps_the_export(tmp_path, sim_log):
    full = tmp_path / "full.rrd"
    full.symlink_to("/dev/full")  # every write: ENOSPC; a device is written into, not replaced
    table = tmp_path / "t.parquet"
    r = mavframes("replay", sim_log[0], "--rrd", full, "--export", table)
    _fails(r, "cannot write")
    assert "No space left on device" in r.stderr
    assert pq.read_table(table).num_rows == _samples(r.stdout) > 0  # the export is complete
    assert os.path.realpath(full) == "/dev/full"


def _file_size_limit(limit_bytes: int):
    """A ``preexec_fn``: writes past ``limit_bytes`` fail with EFBIG (Python ignores SIGXFSZ)."""

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return limit


def test_a_recording_that_fails_midway_stays_readable_and_the_export_completes(tmp_path, sim_log):
    """The recording (1.2 MB) outgrows what the process may write (600 kB) half-way through."""
    rrd, table = tmp_path / "r.rrd", tmp_path / "t.parquet"
    r = mavframes("replay", sim_log[0], "--rrd", rrd, "--export", table,
                  preexec_fn=_file_size_limit(600_000))  # fmt: skip
    line = _fails(r, "cannot write")
    assert "File too large" in line and "the recording up to then is kept" in line
    n = _samples(r.stdout)
    assert pq.read_table(table).num_rows == n  # the export (160 kB) is whole
    assert 0 < rrd.stat().st_size <= 600_000  # cut back to the last whole message
    kept = Recording(rrd, footer=False).column(BODY, QUAT)  # read back by rerun-sdk
    assert 0 < len(kept) <= n  # replay logs column by column: the attitude comes early


def _attitude_frames(n: int):
    mav = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = apm.MAVLink_heartbeat_message(
        apm.MAV_TYPE_FIXED_WING, apm.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3
    )
    out = [hb.pack(mav)]
    for i in range(n):
        out.append(apm.MAVLink_attitude_message(i * 40, 0.1, 0.0, 0.0, 0, 0, 0).pack(mav))
    return out


def test_a_live_recording_that_fails_ends_the_run_and_keeps_the_export(tmp_path):
    cfg = tmp_path / "unbatched.toml"
    cfg.write_text("[align]\nlive_batch_s = 0.0\n")
    port = free_udp_port()
    rrd, table = tmp_path / "r.rrd", tmp_path / "t.parquet"
    mon = start("live", f"udpin:127.0.0.1:{port}", "--passive", "--rrd", rrd, "--export", table,
                "--config", cfg, preexec_fn=_file_size_limit(500_000))  # fmt: skip
    mon.wait_for("listening on")
    stop = threading.Event()

    def feed():  # a steady stream, as from an autopilot, until the monitor has stopped
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for buf in _attitude_frames(100_000):
                if stop.wait(0.005):
                    return
                s.sendto(buf, ("127.0.0.1", port))

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        out, err = mon.finish()  # the run ends by itself when the recording cannot be written
    finally:
        stop.set()
        feeder.join()
    lines = [ln for ln in err.splitlines() if ln.startswith("mavframes:")]
    assert mon.returncode == 2 and len(lines) == 1 and "File too large" in lines[0], err
    n = _samples(out)
    assert pq.read_table(table).num_rows == n > 0
    assert 0 < len(Recording(rrd, footer=False).column(BODY, QUAT)) <= n


@pytest.fixture
def shared_folder(tmp_path):
    """A folder another user (nobody) owns, as /tmp is: sticky and writable by everyone."""
    if os.geteuid() != 0:
        pytest.skip("needs root to give a file to another user")
    folder = tmp_path / "shared"
    folder.mkdir()
    os.chown(folder, 65534, 65534)
    folder.chmod(0o1777)
    return folder


def test_a_read_only_folder_is_one_line_and_nothing_is_made(tmp_path, sim_log):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    r = mavframes("replay", sim_log[0], "--rrd", ro / "r.rrd", preexec_fn=unprivileged)
    assert "Permission denied" in _fails(r, f"cannot record to {ro / 'r.rrd'}")
    r = mavframes("export", sim_log[0], "--out", ro / "t.parquet", preexec_fn=unprivileged)
    _fails(r, "is not writable")
    assert list(ro.iterdir()) == []


def test_no_permission_to_replace_another_users_file_keeps_it(shared_folder, sim_log):
    """In a sticky folder only a file's owner may remove or replace it: EPERM."""
    theirs = [_old(shared_folder / "theirs.rrd"), _old(shared_folder / "theirs.parquet")]
    for p in theirs:
        os.chown(p, 65534, 65534)
        p.chmod(0o666)  # writable by everyone, but not removable by them
    r = mavframes("replay", sim_log[0], "--rrd", theirs[0], "--overwrite",
                  preexec_fn=unprivileged)  # fmt: skip
    assert "Operation not permitted" in _fails(r, "cannot record to")
    r = mavframes("export", sim_log[0], "--out", theirs[1], "--overwrite",
                  preexec_fn=unprivileged)  # fmt: skip
    assert "Operation not permitted" in _fails(r, "cannot write")
    assert [p.read_bytes() for p in theirs] == [OLD, OLD]
    assert sorted(p.name for p in shared_folder.iterdir()) == ["theirs.parquet", "theirs.rrd"]
    assert all(stat.S_ISREG(p.lstat().st_mode) for p in theirs)
