"""The cost of writing the .rrd through mavframes' own file (``RrdWriter``) instead of rerun-sdk's.

A log is read, aligned and derived once; then the whole flight is recorded (``log_flight``, as
``mavframes replay`` does) into an ``.rrd`` several times, alternately through
``open_recording`` (rerun-sdk's FileSink writing into a pipe, a thread copying whole messages
into the file, so that write errors are seen) and through rerun-sdk's FileSink writing the file
itself. Prints the wall and CPU time (every thread of the process) of each recording, its size,
and the load average.

    .venv/bin/python bench/bench_rrd_writer.py /tmp/mavframes-bench-replay-60min-25hz.tlog

(``bench/bench_replay.py`` leaves that 1-hour 25 Hz log in the temporary folder.)
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main() -> None:
    import rerun as rr

    from mavframes.checks import check_vehicles
    from mavframes.config import load_config
    from mavframes.pipeline import read_log
    from mavframes.sinks.rerun_flight import log_flight
    from mavframes.sinks.rerun_memory import batcher_config
    from mavframes.sinks.rerun_open import OpenRecording, open_recording

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("log", type=Path)
    ap.add_argument("--runs", type=int, default=3, help="recordings of each kind")
    args = ap.parse_args()
    cfg = load_config(None)
    flight = read_log(args.log, cfg)
    flags = check_vehicles(flight.vehicles, cfg.checks)
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.runs):
            for mode in ("mavframes' file", "rerun-sdk's file"):
                out = Path(tmp) / "flight.rrd"
                out.unlink(missing_ok=True)
                cpu0, wall0 = _cpu_s(), time.perf_counter()
                if mode == "mavframes' file":
                    opened = open_recording("mavframes", rrd_path=out)
                else:
                    rec = rr.RecordingStream("mavframes", batcher_config=batcher_config(False))
                    rec.set_sinks(rr.FileSink(str(out)))
                    opened = OpenRecording(rec=rec, rrd_path=out)
                log_flight(opened.rec, flight.vehicles, flags, cfg.view, flight.events)
                opened.close()
                print(
                    f"{mode:16s}: {time.perf_counter() - wall0:5.2f} s wall,"
                    f" {_cpu_s() - cpu0:5.2f} s CPU, {out.stat().st_size / 1e6:.1f} MB",
                    flush=True,
                )
    print("load average:", os.getloadavg())


if __name__ == "__main__":
    main()
