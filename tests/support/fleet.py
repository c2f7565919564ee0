"""Helpers of the fleet tests: damaged copies of tlogs made to order, the batch command, file
listings (the fixtures are in ``tests/fleet/conftest.py``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from mavframes.sim import SimConfig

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


def files_under(root: Path) -> dict[str, tuple[int, int]]:
    """Relative path -> (size, mtime_ns) of every file under ``root``."""
    out = {}
    for dirpath, _, names in os.walk(root):
        for n in names:
            p = Path(dirpath) / n
            st = p.stat()
            out[str(p.relative_to(root))] = (st.st_size, st.st_mtime_ns)
    return out
