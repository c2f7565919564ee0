"""``mavframes info`` on a small log against Python's own start-up with numpy and pymavlink.

``info`` reads, aligns and derives the log and prints its report; on a small log almost all of
its time is start-up, so it should take little more than ``python -c "import numpy,
pymavlink.mavutil"`` (the two libraries it cannot do without). Measured, whole process, wall
time, best of ``--repeats`` (the two interleaved, so that a busy moment of the machine hits both;
the CPU time of each child, user + system, is printed too: it depends less on the machine's load):

* **baseline**: ``python -c "import numpy, pymavlink.mavutil"``;
* **info**: the ``mavframes`` console script beside this Python (``python -m mavframes`` if
  there is none) ``info LOG``, stdout to a pipe.

Then, in one more process, which of :data:`mavframes.cli.INFO_DOES_NOT_IMPORT` ``info LOG``
imported (Rerun, pyarrow, typer's pydantic path, the simulator, the live link, the fleet
batches); with ``--importtime``, the slowest imports of that run (``python -X importtime``).

Goal: info's best <= the baseline's best + ``--margin-s`` (0.15 s), and none of those modules
imported; the script exits 1 when either is not met.

Usage: python bench/bench_info_startup.py [--log PATH] [--repeats 15] [--margin-s 0.15]
[--importtime]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SMALL_LOG = (
    Path(__file__).resolve().parents[1].parent
    / "shared"
    / "data"
    / "tlogs"
    / "real_plane_bench_rbunge.tlog"
)

BASELINE = [sys.executable, "-c", "import numpy, pymavlink.mavutil"]

IMPORTED = r"""
import json, sys
from mavframes.cli import INFO_DOES_NOT_IMPORT, main
try:
    main(["info", sys.argv[1]])
except SystemExit as e:
    assert e.code in (0, None), e.code
under = {h: [m for m in sys.modules if m == h or m.startswith(h + ".")]
         for h in INFO_DOES_NOT_IMPORT}
print(json.dumps({h: len(ms) for h, ms in under.items() if ms}), file=sys.stderr)
"""


def _info_command(log: Path) -> list[str]:
    script = Path(sys.executable).parent / "mavframes"
    if script.exists():
        return [str(script), "info", str(log)]
    return [sys.executable, "-m", "mavframes", "info", str(log)]


#: The children's environment: Python's bytecode cache on, as in a user's installation (with
#: ``PYTHONDONTWRITEBYTECODE`` set, mavframes' own modules are compiled from source at every
#: start, ~40 ms; the baseline's numpy and pymavlink were compiled when pip installed them).
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _run(cmd: list[str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system, from the child's rusage) of one run [s]."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise subprocess.CalledProcessError(p.returncode, cmd)
    return wall, usage.ru_utime + usage.ru_stime


def _imported(log: Path) -> dict[str, int]:
    """Which of ``INFO_DOES_NOT_IMPORT`` ``info LOG`` imported: name -> modules under it."""
    import json

    r = subprocess.run(
        [sys.executable, "-c", IMPORTED, str(log)],
        capture_output=True,
        text=True,
        check=True,
        env=ENV,
    )
    return json.loads(r.stderr.strip().splitlines()[-1])


def _slowest_imports(log: Path, n: int = 15) -> list[tuple[int, int, str]]:
    """The ``n`` imports of ``info LOG`` with the largest own time: (self us, cumulative us,
    module)."""
    r = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "mavframes", "info", str(log)],
        capture_output=True,
        text=True,
        check=True,
        env=ENV,
    )
    rows = []
    for line in r.stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        own, total, name = line.removeprefix("import time:").split("|")
        rows.append((int(own), int(total), name.strip()))
    return sorted(rows, reverse=True)[:n]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--log", type=Path, default=SMALL_LOG)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--margin-s", type=float, default=0.15)
    ap.add_argument("--importtime", action="store_true", help="also list the slowest imports")
    args = ap.parse_args()
    if not args.log.is_file():
        print(f"no such log: {args.log}", file=sys.stderr)
        return 2

    import typer

    info_cmd = _info_command(args.log)
    print(f"log: {args.log} ({args.log.stat().st_size} bytes); typer {typer.__version__}")
    print(f"load before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    _run(BASELINE), _run(info_cmd)  # warm the file cache and the bytecode
    runs: dict[str, list[tuple[float, float]]] = {"baseline": [], "info": []}
    for _ in range(args.repeats):
        runs["baseline"].append(_run(BASELINE))
        runs["info"].append(_run(info_cmd))
    print(f"load after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for name, cmd in (("baseline", BASELINE), ("info", info_cmd)):
        wall = [w for w, _ in runs[name]]
        cpu = [c for _, c in runs[name]]
        what = " ".join(cmd[-2:]) if name == "info" else cmd[-1]
        print(
            f"{name:9s} wall best {min(wall):.3f} s, median {statistics.median(wall):.3f} s;"
            f" cpu best {min(cpu):.3f} s ({len(wall)} runs): {what}"
        )
    base = [w for w, _ in runs["baseline"]]
    info = [w for w, _ in runs["info"]]
    cpu_over = min(c for _, c in runs["info"]) - min(c for _, c in runs["baseline"])
    print(f"info - baseline, cpu (best): {cpu_over:+.3f} s")
    over = min(info) - min(base)
    print(f"info - baseline, wall (best): {over:+.3f} s (goal <= {args.margin_s:.3f} s)")
    hit = _imported(args.log)
    print(f"imported of INFO_DOES_NOT_IMPORT (modules under each): {hit or 'none'}")
    if args.importtime:
        print("slowest imports of info (self us, cumulative us, module):")
        for own, total, name in _slowest_imports(args.log):
            print(f"  {own:7d} {total:8d}  {name}")
    ok = over <= args.margin_s and not hit
    print("goal met" if ok else "goal NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
