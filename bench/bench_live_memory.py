"""Memory of a long live flight: RSS after hours of a 25 Hz stream, with and without --export.

A one-minute flight of the built-in simulator (ATTITUDE at 25 Hz, the others at ArduPlane's
rates) is written to a .tlog and parsed once by pymavlink; its messages are then fed again and
again, their boot and arrival clocks moved on by a minute each lap, straight into a
:class:`mavframes.live.LiveSession` (no sockets) as fast as it takes them, recording to an .rrd
file, for ``--hours`` of flight. Each run is its own process; printed: the RSS every simulated
quarter hour, then rows, wall time, the RSS at the last message, after the run's summary and
flags (what ``mavframes live`` prints at its end) and after the export (VmRSS; and the peak,
VmHWM), the export's size. The recording has no footer, as a live run's
(``open_recording(footer=False)``).
Goal: RSS <= 500 MB after 10 hours.

rerun-sdk cuts what was logged into chunks at each tick of its batcher, a wall-clock period;
fed faster than real time the recording would get far fewer (and larger) chunks than a real
flight, and rerun's file sink keeps an index entry per chunk in memory. So the bench flushes the
recording every ``--tick`` seconds of *simulated* time: the chunks a real-time flight makes
(default: the tick mavframes gives a recording written only to a file,
``mavframes.sinks.rerun_memory.FILE_FLUSH_TICK_S``; ``--tick 0.2`` is rerun's default).

Usage: python bench/bench_live_memory.py [--hours 10] [--export] [--tick S]   (one run)
       python bench/bench_live_memory.py --both [--hours 10]       (without, then with export)
"""

from __future__ import annotations

import argparse
import io
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GOAL_MB = 500.0
LAP_S = 60.0


def _status_mb(field: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _lap(tmp: Path) -> list:
    from pymavlink import mavutil

    from mavframes.sim import SimConfig, write_tlog

    path = tmp / "lap.tlog"
    cfg = SimConfig(duration_s=LAP_S, plan="box", wind_speed_mps=8.0, rates_hz={"ATTITUDE": 25.0})
    write_tlog(path, config=cfg)
    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    msgs = []
    while (msg := log.recv_match()) is not None:
        msgs.append(msg)
    return msgs


def run(hours: float, export: bool, tick_s: float | None = None) -> float:
    from rich.console import Console

    from mavframes.config import Config
    from mavframes.live import LiveSession
    from mavframes.report import summary
    from mavframes.sinks.rerun_memory import FILE_FLUSH_TICK_S
    from mavframes.sinks.rerun_open import open_recording

    tick_s = FILE_FLUSH_TICK_S if tick_s is None else tick_s

    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        msgs = _lap(tmp)
        boot_ms0 = {id(m): getattr(m, "time_boot_ms", None) for m in msgs}
        unix0 = {id(m): m._timestamp for m in msgs}
        cfg = Config()
        opened = open_recording("mavframes-bench", rrd_path=tmp / "live.rrd", footer=False)
        out = tmp / "live.parquet"
        session = LiveSession(opened, cfg, export=out if export else None)
        laps = max(1, round(hours * 3600 / LAP_S))
        base = _status_mb("VmRSS")
        start = time.perf_counter()
        t_flush = unix0[id(msgs[0])] + tick_s
        for k in range(laps):
            for m in msgs:
                b = boot_ms0[id(m)]
                if b is not None:
                    m.time_boot_ms = b + int(k * LAP_S * 1000)
                t = unix0[id(m)] + k * LAP_S
                m._timestamp = t
                session.feed(t, m)
                if t >= t_flush:  # the batcher's tick, on the simulated clock
                    opened.rec.flush()
                    t_flush += tick_s
            if (k + 1) % round(900 / LAP_S) == 0:  # every quarter of a simulated hour
                print(
                    f"  {(k + 1) * LAP_S / 3600:g} h: RSS {_status_mb('VmRSS'):.0f} MB,"
                    f" .rrd {(tmp / 'live.rrd').stat().st_size / 1e6:.0f} MB,"
                    f" {time.perf_counter() - start:.0f} s",
                    flush=True,
                )
        flight = (_status_mb("VmRSS"), _status_mb("VmHWM"))
        session.finish()
        opened.close()
        # the end of `mavframes live`: the summary and its flags, then the export
        console = Console(file=io.StringIO(), width=120)
        summary(console, session.tables(), session.flags(), "bench")
        rows = sum(len(d) for d in session.tables())
        ended = _status_mb("VmRSS")
        size = ""
        if export:
            n, _ = session.write_export()
            size = f", export {n} rows, {out.stat().st_size / 1e6:.0f} MB"
        rss, hwm = _status_mb("VmRSS"), _status_mb("VmHWM")
        print(
            f"{hours:g} h{' --export' if export else ''}: {rows} rows in"
            f" {time.perf_counter() - start:.0f} s; RSS {flight[0]:.0f} MB at the last message"
            f" (peak {flight[1]:.0f}), {ended:.0f} MB after the summary, {rss:.0f} MB at the end;"
            f" peak {hwm:.0f} MB ({base:.0f} MB before the first message, {len(msgs)} messages"
            f" a lap){size}; batcher tick {tick_s:g} s simulated"
        )
        return hwm


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hours", type=float, default=10.0)
    p.add_argument("--export", action="store_true")
    p.add_argument("--tick", type=float, default=None, help="batcher tick [s], simulated")
    p.add_argument("--both", action="store_true", help="one process without, one with export")
    a = p.parse_args()
    if a.both:
        worst = 0
        for flag in ([], ["--export"]):
            tick = [] if a.tick is None else ["--tick", str(a.tick)]
            r = subprocess.run([sys.executable, __file__, "--hours", str(a.hours), *flag, *tick])
            worst = max(worst, r.returncode)
        return worst
    hwm = run(a.hours, a.export, a.tick)
    print(f"goal: peak RSS <= {GOAL_MB:.0f} MB: {'met' if hwm <= GOAL_MB else 'NOT met'}")
    return 0 if hwm <= GOAL_MB else 1


if __name__ == "__main__":
    sys.exit(main())
