"""Speed of the Rerun sinks: transform representations, the replay logger, the live logger.

Run: ``.venv/bin/python bench/bench_rerun_sink.py [--rows 144000] [--live-rows 3000]``

1. Transforms: N rotations sent with ``send_columns`` as rerun-sdk-converted 3x3 matrices,
   rerun-sdk-converted quaternions, and a quaternion column prebuilt in Arrow (what
   :mod:`mavframes.sinks.rerun_columns` uses). Times: building the columns, and sending them to
   a file sink up to the end of a blocking flush.
2. Replay: :func:`mavframes.sinks.rerun_columns.log_columns` on a synthetic one-hour flight
   (``--rows`` attitude rows; 144k = 40 Hz for an hour), wall time and rows/s to a .rrd.
3. Live: :class:`mavframes.sinks.rerun_live.LiveLogger` one row at a time; CPU time of the whole
   process (rerun-sdk's encoder and writer threads included) per row, and what that is at 50
   attitude rows/s (the top of 200 messages/s of telemetry) as a share of one core.

The flight is the synthetic one of ``tests/support/flights.py`` (built with the frames core).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

from mavframes import frames
from mavframes.sinks.rerun_arrow import QUATERNION, ArrowBatch, fixed_list_array
from mavframes.sinks.rerun_columns import log_columns
from mavframes.sinks.rerun_live import LiveLogger
from mavframes.sinks.rerun_rows import scene_rows
from mavframes.sinks.rerun_scene import SceneStyle
from mavframes.tables import take_rows

ROOT = Path(__file__).resolve().parents[1]


def _flights():
    """The tests' synthetic flights (``tests/support/flights.py``)."""
    sys.path.insert(0, str(ROOT / "tests"))  # its helpers (support.*)
    from support import flights

    return flights


def _file_recording(path: Path) -> rr.RecordingStream:
    rec = rr.RecordingStream("mavframes-bench")
    rec.set_sinks(rr.FileSink(str(path)))
    return rec


def bench_transforms(n: int, tmp: Path) -> None:
    rng = np.random.default_rng(0)
    phi, theta, psi = (rng.uniform(-1.0, 1.0, n) for _ in range(3))
    R = frames.rot_body_from_ned(phi, theta, psi)
    t = np.arange(n) * 0.025
    print(f"1. transforms, {n} rows (build columns / send + flush), best of 3:")
    R_parent_from_child = frames.transpose(R).astype(np.float32)
    t0 = time.perf_counter()
    q = frames.quat_from_rot_body_from_ned(R)[..., [1, 2, 3, 0]].astype(np.float32)
    t_quat = time.perf_counter() - t0
    print(f"   {'(making them from matrices, frames core)':44s} {t_quat * 1e3:8.1f} ms")

    def matrix():
        return rr.Transform3D.columns(mat3x3=R_parent_from_child)

    def quaternion():
        return rr.Transform3D.columns(quaternion=q)

    def arrow():
        return [quaternion_column(q)]

    for name, build in (
        ("3x3 matrices (rerun-sdk conversion)", matrix),
        ("quaternions (rerun-sdk conversion)", quaternion),
        ("quaternions, prebuilt Arrow column", arrow),
    ):
        best_build = best_send = np.inf
        for k in range(3):
            rec = _file_recording(tmp / f"tf-{k}.rrd")
            t0 = time.perf_counter()
            cols = build()
            t1 = time.perf_counter()
            rec.send_columns(
                "/body", indexes=[rr.TimeColumn("boot_time", duration=t)], columns=cols
            )
            rec.flush()
            t2 = time.perf_counter()
            rec.disconnect()
            best_build, best_send = min(best_build, t1 - t0), min(best_send, t2 - t1)
        print(
            f"   {name:44s} {best_build * 1e3:8.1f} ms / {best_send * 1e3:7.1f} ms"
            f"   ({n / (best_build + best_send) / 1e3:7.0f} k rows/s)"
        )


def bench_replay(n: int, tmp: Path) -> None:
    flights = _flights()
    dt = 3600.0 / n
    derived, _ = flights.synthetic_flight(1, n, dt=dt)
    path = tmp / "replay.rrd"
    t0 = time.perf_counter()
    scene_rows(derived, SceneStyle())
    t_rows = time.perf_counter() - t0
    rec = _file_recording(path)
    t0 = time.perf_counter()
    c0 = time.process_time()
    rows = log_columns(rec, [derived])
    rec.flush()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rec.disconnect()
    print(
        f"2. replay: log_columns of a 1-hour flight, {rows} rows ({1 / dt:.0f} Hz): "
        f"{wall:.2f} s wall (of which the row values {t_rows:.2f} s), {cpu:.2f} s CPU, "
        f"{rows / wall / 1e3:.0f} k rows/s, {path.stat().st_size / 1e6:.1f} MB"
    )


def bench_live(n: int, tmp: Path) -> None:
    flights = _flights()
    derived, _ = flights.synthetic_flight(1, n, dt=0.025)
    singles = [take_rows(derived, slice(i, i + 1)) for i in range(n)]
    print(
        f"3. live: LiveLogger.log of {n - 1} single rows (CPU of the whole process per row; "
        f"share of one core at 50 rows/s):"
    )
    for label in ("rr.log per row",):
        rec = _file_recording(tmp / "live.rrd")
        logger = LiveLogger(rec)
        logger.log(singles[0])  # first sight: static styling and blueprint, not per-row cost
        logger.flush()
        c0, t0 = time.process_time(), time.perf_counter()
        for row in singles[1:]:
            logger.log(row)
        logger.flush()
        rec.flush()
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
        rec.disconnect()
        per_row = cpu / (n - 1)
        print(
            f"   {label:46s} {per_row * 1e6:6.0f} us CPU/row ({wall / (n - 1) * 1e6:5.0f} us "
            f"wall): {per_row * 50 * 100:4.1f} % of a core"
        )

    c0 = time.process_time()
    for i in range(n):
        take_rows(derived, slice(i, i + 1))
    print(
        f"   (for scale: slicing one row out of a table with take_rows: "
        f"{(time.process_time() - c0) / n * 1e6:.0f} us)"
    )


def quaternion_column(q_xyzw) -> rr.ComponentColumn:
    """A ``Transform3D:quaternion`` column, one ``(x, y, z, w)`` per row, for ``send_columns``."""
    return rr.ComponentColumn(QUATERNION, ArrowBatch(fixed_list_array(q_xyzw, 4)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=144_000, help="replay/transform rows")
    ap.add_argument("--live-rows", type=int, default=3_000, help="live logger rows")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        bench_transforms(args.rows, tmp)
        bench_replay(args.rows, tmp)
        bench_live(args.live_rows, tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
