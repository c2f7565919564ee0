"""The DataFlash ``.bin`` reader against pymavlink's DFReader.

    .venv/bin/python bench/bench_dataflash.py [--duration-s 3600] [--repeats 3] [--log PATH]

Log: a 1-hour ArduPlane-like onboard log from the simulator's writer
(``mavframes.sim.dataflash.write_bin``: ATT at 25 Hz, two EKF cores, ArduPlane 4.7's layouts),
cached in ``$TMPDIR/mavframes-bench/dataflash_<duration>s.bin``; ``--log`` reads another file
instead (e.g. the shared SITL log).

Measured, in this process: ``read_dataflash(path)`` (every record of every type, best of
``--repeats``); the source read that ``replay`` / ``export`` / ``info`` do (the types the mapping
reads, then the mapping to SI columns); and DFReader: ``DFReader_binary(path)`` and a
``recv_match()`` loop fetching every field of every message (once: it is slow). Checked: the
same count per type, and every field of every 499th record of each type equal. Goal: the reader
at least 30x faster than DFReader. Exits non-zero when a check or the goal fails.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mavframes.config import Config
from mavframes.ingest.logs.dataflash import read_dataflash
from mavframes.ingest.logs.dataflash_format import read as read_source_bin
from mavframes.sim import SimConfig
from mavframes.sim.dataflash import write_bin

GOAL_RATIO = 30.0
STRIDE = 499


def _log(duration_s: float) -> Path:
    folder = Path(os.environ.get("TMPDIR", tempfile.gettempdir())) / "mavframes-bench"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"dataflash_{int(duration_s)}s.bin"
    if not path.exists():
        t = time.perf_counter()
        res = write_bin(path, SimConfig(duration_s=duration_s, wind_speed_mps=6.0))
        print(f"wrote {path}: {res.bytes / 1e6:.1f} MB in {time.perf_counter() - t:.1f} s")
    return path


def _best(fn, repeats: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def _dfreader(path: Path) -> tuple[float, dict[str, dict[str, list]], dict[str, int]]:
    from pymavlink import DFReader

    t = time.perf_counter()
    reader = DFReader.DFReader_binary(str(path))
    counts: dict[str, int] = {}
    sample: dict[str, dict[str, list]] = {}
    while True:
        m = reader.recv_match()
        if m is None:
            break
        name = m.get_type()
        values = [getattr(m, f) for f in m.get_fieldnames()]
        k = counts.get(name, 0)
        counts[name] = k + 1
        if k % STRIDE == 0:
            cols = sample.setdefault(name, {f: [] for f in m.get_fieldnames()})
            for f, v in zip(m.get_fieldnames(), values, strict=True):
                cols[f].append(v)
    return time.perf_counter() - t, sample, counts


def _same(ours: np.ndarray, theirs: list) -> bool:
    if ours.dtype == object or ours.ndim > 1:
        return all(
            a == b if isinstance(b, (str, bytes)) else list(a) == list(b)
            for a, b in zip(ours.tolist(), theirs, strict=True)
        )
    return np.array_equal(
        np.asarray(ours, dtype=np.float64), np.asarray(theirs, dtype=np.float64), equal_nan=True
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=3600.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--log", type=Path, default=None)
    args = ap.parse_args()
    path = args.log or _log(args.duration_s)
    size_mb = path.stat().st_size / 1e6
    print(f"log {path} ({size_mb:.1f} MB); load average {os.getloadavg()[0]:.2f}")

    t_all, log = _best(lambda: read_dataflash(path), args.repeats)
    n = log.stats.records
    print(f"read_dataflash (every type): {t_all:.3f} s, {n / t_all / 1e6:.2f} M records/s,"
          f" {size_mb / t_all:.0f} MB/s, {n} records")  # fmt: skip
    t_src, src = _best(lambda: read_source_bin(path, Config()), args.repeats)
    att = len(src.messages["ATTITUDE"]["t_boot_s"])
    print(f"source read (types mapped + SI mapping): {t_src:.3f} s, {att} attitude rows")

    t_df, sample, counts = _dfreader(path)
    print(f"DFReader recv_match, every field: {t_df:.2f} s, {sum(counts.values())} messages")
    ok = True
    ours = {k: v for k, v in log.stats.per_type.items() if v}
    if counts != ours:
        diff = {k: (ours.get(k), counts.get(k)) for k in set(ours) | set(counts)
                if ours.get(k) != counts.get(k)}  # fmt: skip
        print(f"COUNTS DIFFER (ours, DFReader): {diff}")
        ok = False
    for name, cols in sample.items():
        for f, values in cols.items():
            if not _same(log.column(name, f)[::STRIDE], values):
                print(f"VALUES DIFFER: {name}.{f}")
                ok = False
    print("parity: " + ("identical counts and sampled values" if ok else "FAILED"))
    ratio, ratio_src = t_df / t_all, t_df / t_src
    print(f"ratio: {ratio:.0f}x (every type), {ratio_src:.0f}x (source read); goal {GOAL_RATIO:g}x")
    return 0 if ok and ratio >= GOAL_RATIO else 1


if __name__ == "__main__":
    sys.exit(main())
