"""ULog reader speed against plain pyulog, on a 1-hour simulated PX4 log.

Usage: python bench/bench_decode_ulog.py [--duration-s 3600] [--repeats 3] [--attitude-hz 10]

The log comes from the built-in simulator (``mavframes.sim.ulog.write_ulog``: 12 PX4 topics,
10 Hz attitude (``--attitude-hz``) and positions, 4 Hz wind/baro/GPS, 1 Hz status, about 93
samples/s), cached in the temp directory by duration and rate, so reruns skip the writing.
Measured, best of ``--repeats``, in this process:

* ``pyulog (all)``: ``pyulog.ULog(path)``, every topic parsed (what ``ulog_info`` does);
* ``pyulog (topics)``: ``pyulog.ULog(path, message_name_filter_list=TOPICS)``, the topics
  mavframes reads;
* ``mavframes``: :func:`mavframes.ingest.logs.ulog.read_ulog`, that parse plus the mapping into SI
  columns in MAVLink's vocabulary (``ingest/logs/ulog.py``);
* ``mavframes read_log``: the whole replay pipeline of the file (read, align, derive).

It checks that the reader returns every vehicle_attitude sample pyulog parsed and exits non-zero
if not. Samples/s counts the data samples of the topics read.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path


def _best(fn, repeats: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=3600.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--attitude-hz",
        type=float,
        default=10.0,
        help="rate of vehicle_attitude (and vehicle_angular_velocity) [Hz]",
    )
    args = ap.parse_args(argv)

    from pyulog import ULog

    from mavframes.ingest.logs.ulog import TOPICS, read_ulog
    from mavframes.pipeline import read_log
    from mavframes.sim import SimConfig
    from mavframes.sim.ulog import write_ulog

    folder = Path(tempfile.gettempdir()) / "mavframes-bench"
    folder.mkdir(exist_ok=True)
    path = folder / f"decode_{args.duration_s:g}s_att{args.attitude_hz:g}hz.ulg"
    if not path.exists():
        t0 = time.perf_counter()
        cfg = SimConfig(duration_s=args.duration_s, rates_hz={"ATTITUDE": args.attitude_hz})
        res = write_ulog(path, config=cfg)
        print(f"wrote {path} ({res.bytes / 1e6:.1f} MB, {res.frames} messages) "
              f"in {time.perf_counter() - t0:.2f} s")  # fmt: skip
    size_mb = path.stat().st_size / 1e6
    print(f"log: {path} ({size_mb:.1f} MB, {args.duration_s:g} s of flight)")
    print(f"load: {os.getloadavg()[0]:.2f} (1-min average) on {os.cpu_count()} cores")

    t_all, u_all = _best(lambda: ULog(str(path)), args.repeats)
    t_top, u_top = _best(lambda: ULog(str(path), message_name_filter_list=list(TOPICS)),
                         args.repeats)  # fmt: skip
    t_ours, log = _best(lambda: read_ulog(path), args.repeats)
    t_pipe, _ = _best(lambda: read_log(path), args.repeats)
    samples = sum(len(d.data["timestamp"]) for d in u_top.data_list)
    n_att = len(u_all.get_dataset("vehicle_attitude").data["timestamp"])
    ok = len(log.messages["ATTITUDE"]["t_boot_s"]) == n_att and sum(log.topics.values()) == samples
    rows = [
        ("pyulog (all topics)", t_all),
        ("pyulog (topics read)", t_top),
        ("mavframes read_ulog", t_ours),
        ("mavframes read_log (+align, derive)", t_pipe),
    ]
    for name, t in rows:
        print(
            f"{name:38s} {t:7.3f} s  {samples / t / 1e6:6.2f} M samples/s  {size_mb / t:6.1f} MB/s"
        )
    print(f"mapping to MAVLink columns: {100 * (t_ours - t_top) / t_top:+.0f}% over pyulog's parse")
    if not ok:
        print("FAIL: the reader lost samples pyulog parsed", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
