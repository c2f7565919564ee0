"""Fixtures of the fleet tests: a folder of logs of every kind, and batches run over it once.

The folder holds simulated flights (one with two vehicles, one with a pitot blocked for a known
span), damaged copies of a simulated and of a real log (checksums broken at known frames, a cut
last record), files that are not logs but are named like them (empty, random bytes, text), and
files that are not logs at all (ignored). The shared real logs are a second input.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mavframes.sim import SimConfig, write_tlog

from support.tamper import rewrite_tlog

#: Frames whose payload the damaged copy breaks (their checksum then fails).
BROKEN_FRAMES = (100, 250, 400)
#: The pitot of pitot.tlog reads 0.3 m/s from 40 s to 70 s of flight.
PITOT_BLOCKED_S = (40.0, 70.0)
PITOT_SIM = SimConfig(duration_s=120.0, wind_speed_mps=6.0, wind_from_deg=200.0, sysid=9)
#: Files among the simulated ones that are named like logs but are not: the batch's errors.
NOT_LOGS = ("empty.tlog", "random.tlog", "nested/text.bin")
IGNORED = ("notes.txt", "nested/deeper/picture.png")


def frame_offsets(data: bytes) -> list[int]:
    """Byte offsets of the frames of a clean tlog (8-byte timestamp, then the frame)."""
    offsets, pos = [], 0
    while pos + 10 <= len(data):
        frame = pos + 8
        magic, length = data[frame], data[frame + 1]
        assert magic in (0xFD, 0xFE), "not a clean tlog"
        size = (12 + length if magic == 0xFD else 8 + length) + (
            13 if magic == 0xFD and data[frame + 2] & 1 else 0
        )
        offsets.append(frame)
        pos = frame + size
    return offsets


def break_frames(src: Path, dst: Path, which=BROKEN_FRAMES) -> Path:
    """A copy of ``src`` with one payload byte of each frame in ``which`` flipped."""
    data = bytearray(src.read_bytes())
    offs = frame_offsets(bytes(data))
    for k in which:
        header = 10 if data[offs[k]] == 0xFD else 6  # MAVLink 2 / 1
        data[offs[k] + header] ^= 0xFF  # the first payload byte (the checksum's if none)
    dst.write_bytes(bytes(data))
    return dst


def mavframes_batch(*args, timeout: float = 180.0) -> subprocess.CompletedProcess:
    """``python -m mavframes batch ARGS`` (stderr not a terminal: one line per log)."""
    return subprocess.run(
        [sys.executable, "-m", "mavframes", "batch", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="session")
def fleet_logs(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("fleet_logs")
    (root / "nested" / "deeper").mkdir(parents=True)
    write_tlog(root / "calm.tlog", config=SimConfig(duration_s=60.0), extra_streams=False)
    write_tlog(
        root / "nested" / "cross.tlog",
        config=SimConfig(duration_s=90.0, wind_speed_mps=8.0, wind_from_deg=300.0, sysid=7),
        extra_streams=False,
    )
    write_tlog(
        root / "nested" / "deeper" / "pair.tlog",
        config=[SimConfig(duration_s=60.0, sysid=2), SimConfig(duration_s=45.0, sysid=3)],
        extra_streams=False,
    )
    clean = root / "nested" / "pitot_clean.tlog"
    write_tlog(clean, config=PITOT_SIM, extra_streams=False)
    t0 = PITOT_SIM.start_unix_s + PITOT_SIM.boot_offset_s
    lo, hi = PITOT_BLOCKED_S

    def block(t, msg):
        if msg.get_type() == "VFR_HUD" and lo <= t - t0 < hi:
            msg.airspeed = 0.3
        return msg

    rewrite_tlog(clean, root / "pitot.tlog", block)
    clean.unlink()
    break_frames(root / "calm.tlog", root / "nested" / "calm_damaged.tlog")
    (root / "empty.tlog").write_bytes(b"")
    (root / "random.tlog").write_bytes(np.random.default_rng(1).bytes(5000))
    (root / "nested" / "text.bin").write_text("not a dataflash log\n" * 20)
    (root / "notes.txt").write_text("flight notes\n")
    (root / "nested" / "deeper" / "picture.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    return root


@pytest.fixture(scope="session")
def damaged_real(tmp_path_factory, tlog_dir) -> Path:
    """Damaged copies of a real log: three frames broken, and the last record cut short."""
    root = tmp_path_factory.mktemp("damaged_real")
    src = tlog_dir / "ap_plane45_sitl_arspd.tlog"
    data = src.read_bytes()
    break_frames(src, root / "arspd_broken.tlog")
    (root / "arspd_cut.tlog").write_bytes(data[: frame_offsets(data)[-1] + 5])
    return root


@pytest.fixture(scope="session")
def local_batch(tmp_path_factory, fleet_logs, damaged_real, tlog_dir):
    """The batch over every input with the local pool (2 workers): (dataset, the process)."""
    out = tmp_path_factory.mktemp("local") / "fleet"
    done = mavframes_batch(fleet_logs, damaged_real, tlog_dir, "--out", out, "--workers", 2)
    assert done.returncode == 0, done.stderr
    return out, done


@pytest.fixture
def copy_of(tmp_path):
    """A copy of a dataset folder to change in one test."""

    def copy(src: Path) -> Path:
        dst = tmp_path / "copy"
        shutil.copytree(src, dst)
        return dst

    return copy


def files_under(root: Path) -> dict[str, tuple[int, int]]:
    """Relative path -> (size, mtime_ns) of every file under ``root``."""
    out = {}
    for dirpath, _, names in os.walk(root):
        for n in names:
            p = Path(dirpath) / n
            st = p.stat()
            out[str(p.relative_to(root))] = (st.st_size, st.st_mtime_ns)
    return out
