"""Fixtures of the fleet tests: a folder of logs of every kind, and a batch run over it once.

The folder holds simulated flights (one with two vehicles, one with a pitot blocked for a known
span), damaged copies of a simulated and of a real log (checksums broken at known frames, a cut
last record), files that are not logs but are named like them (empty, random bytes, text), and
files that are not logs at all (ignored). The shared real logs are a further input.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from mavframes.sim import SimConfig, write_tlog

from support.fleet import PITOT_BLOCKED_S, PITOT_SIM, break_frames, frame_offsets, mavframes_batch
from support.shared import (
    PLANE45_BIN,
    PX4_BENCH_ULG,
    SHARED_DATAFLASH,
    SHARED_ULOG,
    shared_log,
)
from support.tamper import rewrite_tlog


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
def other_formats() -> list[Path]:
    """A real ArduPilot DataFlash log and a real PX4 ULog, named on the command line."""
    return [
        shared_log(SHARED_DATAFLASH / PLANE45_BIN),
        shared_log(SHARED_ULOG / PX4_BENCH_ULG),
    ]


@pytest.fixture(scope="session")
def inputs(fleet_logs, damaged_real, tlog_dir, other_formats) -> list[Path]:
    """Every input of the batch: two folders of made logs, the shared tlogs, a .BIN, a .ulg."""
    return [fleet_logs, damaged_real, tlog_dir, *other_formats]


@pytest.fixture(scope="session")
def local_batch(tmp_path_factory, inputs):
    """The batch over every input with the local pool (2 workers): (dataset, the process)."""
    out = tmp_path_factory.mktemp("local") / "fleet"
    done = mavframes_batch(*inputs, "--out", out, "--workers", 2)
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
