"""A 1-hour ArduPlane-like log to a complete .rrd: mavframes replay against the simple way.

Both pipelines, in the same run, on the same file (the built-in simulator's 1-hour flight with
ArduPlane's full message mix and ATTITUDE at 25 Hz, the rate ``mavframes live`` asks for:
90,000 attitude samples, about 590,000 frames, generated with pymavlink's encoder and cached
between runs; ``--attitude-hz 10`` gives the simulator's default mix, 36,000 samples):

* **mavframes**: the whole ``mavframes replay LOG --rrd OUT`` process (start-up and imports
  included): vectorised decode, alignment, derivation, ``send_columns`` in chunks.
* **straightforward**: pymavlink's ``mavlink_connection(LOG).recv_match(type=[...])`` loop, each
  message through the same alignment and derivation one attitude sample at a time, and one
  ``rr.log`` family per sample of the same scene (the live logger, per sample).

Both write the full scene; the script checks both recordings hold every attitude sample.
Goals: mavframes <= 2 s wall on 2 cores, >= 50x faster than the straightforward pipeline, peak
memory <= 400 MB.

Usage: python bench/bench_replay.py [--minutes M] [--attitude-hz HZ] [--no-straightforward]
(defaults 60 and 25; the straightforward pipeline takes about 9 minutes at 25 Hz)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STRAIGHTFORWARD = r"""
import sys, time
import rerun as rr
from pymavlink import mavutil
from mavframes.config import Config
from mavframes.ingest.dialect import wanted_types
from mavframes.live import LiveMonitor
from mavframes.pipeline import enum_names
from mavframes.sinks.rerun_live import LiveLogger
from mavframes.sinks.rerun_open import open_recording

log, out = sys.argv[1], sys.argv[2]
cfg = Config()
opened = open_recording("mavframes-bench", rrd_path=out)
monitor = LiveMonitor(cfg, cfg.derive, enum_names("ardupilotmega"), batch_s=0.0)
logger = LiveLogger(opened.rec)
conn = mavutil.mavlink_connection(log, dialect="ardupilotmega", robust_parsing=True)
types = list(wanted_types())
rows = 0
while (msg := conn.recv_match(type=types)) is not None:
    for d in monitor.feed(msg._timestamp, msg):
        logger.log(d)
        rows += len(d)
for d in monitor.flush():
    logger.log(d)
    rows += len(d)
opened.close()
print(rows)
"""


def _log(minutes: float, attitude_hz: float) -> Path:
    from mavframes.sim import SimConfig, write_tlog

    name = f"mavframes-bench-replay-{minutes:g}min-{attitude_hz:g}hz.tlog"
    path = Path(tempfile.gettempdir()) / name
    if not path.exists():
        tmp = path.with_suffix(".partial")
        cfg = SimConfig(duration_s=60.0 * minutes, rates_hz={"ATTITUDE": attitude_hz})
        write_tlog(tmp, config=cfg, extra_streams=True, seed=1)
        tmp.rename(path)
    return path


def _run(cmd: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return time.perf_counter() - t0, r.stdout


def _load() -> str:
    """The 1, 5 and 15-minute load averages (as ``uptime`` prints them)."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _timed(cmd: list[str]) -> tuple[float, float, float]:
    """Run ``cmd`` (output discarded): wall [s], CPU user + sys [s], peak RSS [MB] of that
    process alone (``wait4``'s resource usage)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, cmd, stderr=err)
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def _attitude_rows(rrd: Path) -> int:
    """Rows of the body transform in a recording (one per attitude sample)."""
    from rerun.chunk import RrdReader

    body = "/world/sys1_comp1/vehicle/v1/v2/body"
    reader = RrdReader(rrd)
    return sum(
        c.to_record_batch().num_rows
        for c in reader.stream()
        if c.entity_path == body and not c.is_static
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--attitude-hz", type=float, default=25.0)
    ap.add_argument("--no-straightforward", action="store_true", help="time mavframes only")
    args = ap.parse_args()
    log = _log(args.minutes, args.attitude_hz)
    size_mb = log.stat().st_size / 1e6
    print(f"log: {log} ({size_mb:.1f} MB)")
    with tempfile.TemporaryDirectory() as tmp:
        fast_rrd, slow_rrd = Path(tmp) / "fast.rrd", Path(tmp) / "slow.rrd"
        cmd = [sys.executable, "-m", "mavframes", "replay", str(log), "--rrd", str(fast_rrd),
               "--overwrite"]  # fmt: skip
        _timed(cmd)  # warm the page cache and the import caches
        runs = []
        for k in range(3):
            fast_rrd.unlink()  # an existing recording is not replaced without --overwrite
            before = _load()
            runs.append(_timed(cmd))
            wall, cpu, rss = runs[-1]
            print(
                f"  run {k + 1}: {wall:.2f} s wall, CPU {cpu:.2f} s (user + sys),"
                f" peak RSS {rss:.0f} MB; load average {before} before, {_load()} after"
            )
        fast_s = min(r[0] for r in runs)
        cpu_s = min(r[1] for r in runs)
        peak_mb = max(r[2] for r in runs)
        fast_rows = _attitude_rows(fast_rrd)
        print(
            f"mavframes replay: {fast_s:.2f} s wall (best of 3, whole process), CPU"
            f" {cpu_s:.2f} s (best of 3), peak RSS {peak_mb:.0f} MB (worst of 3),"
            f" {fast_rows} attitude samples; {os.cpu_count()} CPUs, load average {_load()}"
        )
        if args.no_straightforward:
            print(
                f"wall goal <= 2 s: {'met' if fast_s <= 2.0 else 'NOT met'}; memory goal"
                f" <= 400 MB: {'met' if peak_mb <= 400 else 'NOT met'}"
            )
            return
        slow_s, out = _run([sys.executable, "-c", STRAIGHTFORWARD, str(log), str(slow_rrd)])
        slow_rows = _attitude_rows(slow_rrd)
        print(
            f"straightforward (recv_match + rr.log per sample): {slow_s:.1f} s,"
            f" {slow_rows} attitude samples"
        )
    assert fast_rows == slow_rows == int(out.strip()), (fast_rows, slow_rows, out)
    print(
        f"ratio: {slow_s / fast_s:.0f}x (goal >= 50x); wall goal <= 2 s:"
        f" {'met' if fast_s <= 2.0 else 'NOT met'}; memory goal <= 400 MB:"
        f" {'met' if peak_mb <= 400 else 'NOT met'}"
    )
    sys.exit(0 if slow_s / fast_s >= 50 and fast_s <= 2.0 and peak_mb <= 400 else 1)


if __name__ == "__main__":
    main()
