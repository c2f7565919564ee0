"""``mavframes batch`` over many one-hour logs: throughput per core, 1 -> 2 worker speed-up, memory.

One simulated hour (``mavframes.sim.write_tlog``, ArduPlane's whole stream, ~22 MB) is written
once and copied ``--logs`` times; each copy gets one more record at its end (a ground station's
HEARTBEAT whose ``custom_mode`` is the copy's number), so every copy has its own content hash
and is read in full, with the same work. For each worker count the whole ``mavframes batch
FOLDER --out DATASET --workers N`` process runs into a fresh dataset. Measured: wall time, logs
per second per worker, the speed-up from the first worker count to the last, the peak resident
memory of each worker process (sampled every 50 ms with psutil) and the largest ``ru_maxrss``
among the batch's processes (exact, includes the driver). Checked: every run wrote the same
flights.parquet with every log in it. ``uptime`` is printed before and after each run: the
figures mean little on a loaded machine.

Goals: speed-up >= 1.8 from 1 to 2 workers; peak memory per worker <= 500 MB.

    .venv/bin/python bench/bench_fleet.py [--logs 200] [--minutes 60] [--workers 1,2]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil
import pyarrow.parquet as pq

CACHE = Path(tempfile.gettempdir()) / "mavframes-bench"


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def one_hour(minutes: float) -> Path:
    from mavframes.sim import write_tlog

    path = CACHE / f"fleet_{minutes:g}min.tlog"
    if not path.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".part")
        write_tlog(tmp, duration_s=minutes * 60.0, extra_streams=True)
        tmp.rename(path)
    return path


def distinct_copies(src: Path, folder: Path, n: int) -> list[Path]:
    """``n`` copies of ``src``, each with one ground-station HEARTBEAT of its own appended."""
    from pymavlink.dialects.v20 import ardupilotmega as apm

    data = src.read_bytes()
    last_us = struct.unpack(">Q", data[-_last_record_len(data) :][:8])[0]
    mav = apm.MAVLink(None, srcSystem=255, srcComponent=190)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for k in range(n):
        hb = apm.MAVLink_heartbeat_message(6, 8, 0, k, 4, 3)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID
        path = folder / f"flight_{k:04d}.tlog"
        path.write_bytes(data + struct.pack(">Q", last_us + 1000) + hb.pack(mav))
        out.append(path)
    return out


def _last_record_len(data: bytes) -> int:
    """Length of the last record of a clean tlog (walks the records from the start)."""
    pos = last = 0
    while pos < len(data):
        frame = pos + 8
        v2 = data[frame] == 0xFD
        size = (12 if v2 else 8) + data[frame + 1] + (13 if v2 and data[frame + 2] & 1 else 0)
        last, pos = pos, frame + size
    return len(data) - last


def run(folder: Path, out: Path, workers: int) -> dict:
    """One whole batch process; wall time and the peak RSS of each of its worker processes."""
    cmd = [sys.executable, "-m", "mavframes", "batch", str(folder), "--out", str(out)]
    cmd += ["--workers", str(workers)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    peaks: dict[int, int] = {}
    stop = threading.Event()

    def sample() -> None:
        parent = psutil.Process(proc.pid)
        while not stop.wait(0.05):
            try:
                for c in parent.children(recursive=True):
                    try:
                        peaks[c.pid] = max(peaks.get(c.pid, 0), c.memory_info().rss)
                    except psutil.NoSuchProcess:
                        pass
            except psutil.NoSuchProcess:
                return

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    stdout, _ = proc.communicate()
    wall = time.perf_counter() - t0
    stop.set()
    sampler.join()
    if proc.returncode != 0:
        raise SystemExit(f"batch failed ({proc.returncode}): {stdout}")
    maxrss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {
        "wall_s": wall,
        "worker_peaks_mb": sorted(p / 1e6 for p in peaks.values()),
        "maxrss_mb": max(maxrss, before) / 1e3,  # kB on Linux
        "summary": stdout.strip(),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=200, help="how many logs (default 200)")
    ap.add_argument("--minutes", type=float, default=60.0, help="length of each log")
    ap.add_argument("--workers", default="1,2", help="worker counts to run, e.g. 1,2")
    ap.add_argument("--keep", action="store_true", help="keep the logs and datasets")
    args = ap.parse_args()
    counts = [int(w) for w in args.workers.split(",")]
    print(f"machine: {os.cpu_count()} cores; {uptime()}")
    t0 = time.perf_counter()
    src = one_hour(args.minutes)
    work = Path(tempfile.mkdtemp(prefix="bench-fleet-", dir=CACHE))
    try:
        logs = distinct_copies(src, work / "logs", args.logs)
        size_mb = sum(p.stat().st_size for p in logs) / 1e6
        print(
            f"{args.logs} logs of {args.minutes:g} min ({size_mb / args.logs:.1f} MB each,"
            f" {size_mb:.0f} MB) ready in {time.perf_counter() - t0:.1f} s"
        )
        results = {}
        for w in counts:
            print(f"-- {w} worker(s); before: {uptime()}")
            r = run(work / "logs", work / f"fleet_{w}", w)
            results[w] = r
            peaks = r["worker_peaks_mb"]
            print(f"   after: {uptime()}")
            print(
                f"   wall {r['wall_s']:.1f} s: {args.logs / r['wall_s']:.2f} logs/s,"
                f" {args.logs / r['wall_s'] / w:.2f} logs/s per worker,"
                f" {size_mb / r['wall_s']:.0f} MB/s"
            )
            print(
                f"   peak RSS per process [MB]: {', '.join(f'{p:.0f}' for p in peaks)};"
                f" largest ru_maxrss {r['maxrss_mb']:.0f} MB"
            )
            print(f"   {r['summary']}")
        tables = [pq.read_table(work / f"fleet_{w}" / "flights.parquet") for w in counts]
        assert all(t.num_rows == args.logs for t in tables), "a log is missing"
        ok = True
        first = tables[0].to_pandas()
        for w, t in zip(counts[1:], tables[1:], strict=True):
            other = t.to_pandas()
            differ = [c for c in first.columns if not first[c].equals(other[c])]
            if differ:
                ok = False
                for c in differ:
                    rows = (first[c] != other[c]) & ~(first[c].isna() & other[c].isna())
                    print(
                        f"flights.parquet differs with {w} workers in {c}: {int(rows.sum())} rows,"
                        f" e.g. {first.loc[rows, c].head(2).tolist()} vs"
                        f" {other.loc[rows, c].head(2).tolist()}"
                    )
                args.keep = True
        print("flights.parquet: the same with every worker count" if ok else f"kept {work}")
        if len(counts) > 1:
            lo, hi = counts[0], counts[-1]
            speedup = results[lo]["wall_s"] / results[hi]["wall_s"]
            goal = 1.8 if (lo, hi) == (1, 2) else None
            print(
                f"speed-up {lo} -> {hi} workers: {speedup:.2f}x"
                + (f" (goal >= {goal})" * bool(goal))
            )
            ok &= goal is None or speedup >= goal
        worst = max(max(r["worker_peaks_mb"], default=0) for r in results.values())
        print(f"peak memory of a worker: {worst:.0f} MB (goal <= 500 MB)")
        ok &= worst <= 500
        print("goals met" if ok else "goals NOT met")
        return 0 if ok else 1
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
