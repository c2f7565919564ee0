"""The live layout when many vehicles appear at once: sent whole per vehicle, or coalesced.

N simulated vehicles (``mavframes.sim``, distinct sysids, all starting together) are read,
aligned and derived, and their rows fed to the live logger (``LiveLogger``, paced as live) in
arrival order, into an ``.rrd``, three times: the layout sent for every new vehicle and naming
every vehicle (``LAYOUT_PERIOD_S = 0``, what the live path did first), coalesced (at most once
per ``LAYOUT_PERIOD_S``, 1 s) and naming every vehicle, and coalesced naming at most
``LAYOUT_VEHICLES`` (16; the live path now). Prints the layouts sent, the ``.rrd`` size and
the CPU time of logging, for each mode, and ``uptime``. The flights are short (1 s: 10 rows
per vehicle) so that the layouts, not the rows, are what is measured (rows fed faster than real
time also cost more per row with more vehicles: Rerun's batcher cuts one chunk per entity per
flush).

    .venv/bin/python bench/bench_layout.py --vehicles 8
    .venv/bin/python bench/bench_layout.py --vehicles 8,32,128
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np


def _rows(n_vehicles: int, seconds: float, folder: Path):
    from mavframes import sim
    from mavframes.pipeline import read_log
    from mavframes.tables import take_rows

    configs = [sim.SimConfig(duration_s=seconds, sysid=k + 1) for k in range(n_vehicles)]
    path = folder / "fleet.tlog"
    sim.write_tlog(path, config=configs, extra_streams=False)
    flight = read_log(path)
    singles = [
        (float(d.aligned.t_unix_s[i]), k, take_rows(d, slice(i, i + 1)))
        for k, d in enumerate(flight.vehicles)
        for i in range(len(d))
    ]
    return [row for _, _, row in sorted(singles, key=lambda s: (s[0], s[1]))]


MODES = ("per vehicle", "coalesced", "capped")


def run(rows, mode: str, folder: Path) -> tuple[int, int, float]:
    """(layouts sent, .rrd bytes, CPU seconds of logging and closing)."""
    from mavframes.sinks import rerun_live
    from mavframes.sinks.rerun_open import open_recording

    rerun_live.LAYOUT_PERIOD_S = 0.0 if mode == "per vehicle" else 1.0
    listed = rerun_live.LAYOUT_VEHICLES if mode == "capped" else len(rows)
    rrd = folder / f"layout-{mode.replace(' ', '-')}.rrd"
    cpu0 = time.process_time()
    opened = open_recording("mavframes-bench", rrd_path=rrd, overwrite=True, footer=False)
    logger = rerun_live.LiveLogger(opened.rec, pace_s=0.35, layout_vehicles=listed)
    for row in rows:
        logger.log(row)
        logger.pump(float(row.aligned.t_unix_s[-1]))
    logger.flush()
    opened.close()
    return logger.layouts_sent, rrd.stat().st_size, time.process_time() - cpu0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", default="8", help="comma-separated vehicle counts")
    ap.add_argument("--seconds", type=float, default=1.0, help="flight time of each vehicle")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in [int(v) for v in args.vehicles.split(",")]:
            rows = _rows(n, args.seconds, folder)
            for mode in MODES:
                sent, size, cpu = run(rows, mode, folder)
                print(
                    f"{n:4d} vehicles, {len(rows)} rows, {mode:11s}: {sent:4d} layouts,"
                    f" {size / 1e6:7.2f} MB .rrd, {cpu:6.2f} s CPU"
                    f" ({np.float64(cpu) / len(rows) * 1e3:.3f} ms/row)"
                )
    print("uptime:", os.getloadavg())


if __name__ == "__main__":
    main()
