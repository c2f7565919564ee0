"""CPU of the whole live monitor (`mavframes live`, a real process) at about 200 messages/s.

The built-in simulated autopilot streams ArduPlane's message mix over UDP on 127.0.0.1 at
real time (another process); the monitor asks for its usual rates, with ATTITUDE_QUATERNION
too, so that about 200 messages/s arrive (attitude at 25 Hz), and records to an .rrd file. The
monitor's CPU (user + system, all threads, from /proc) is measured over the steady part of the
run, after its start-up. Goal: under 10 % of one core.

Usage: python bench/bench_live_cpu.py [seconds]   (default 30)
Extra settings for the monitor (TOML, e.g. "[align]\nlive_batch_s = 0.1"): MAVFRAMES_BENCH_CONFIG.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STEADY_AFTER_S = 6.0  # imports, link set-up and the first stream requests are done by then
EXTRA = os.environ.get("MAVFRAMES_BENCH_CONFIG", "").replace("\\n", "\n")


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main(seconds: float = 30.0) -> float:
    port = _free_port()
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "bench.toml"
        cfg.write_text("[link.stream_rates_hz]\nATTITUDE_QUATERNION = 25.0\n" + EXTRA)
        mon = subprocess.Popen(
            [sys.executable, "-m", "mavframes", "live", f"udpin:127.0.0.1:{port}",
             "--rrd", str(Path(tmp) / "live.rrd"), "--duration", str(seconds + STEADY_AFTER_S),
             "--config", str(cfg)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        time.sleep(2.0)
        ap = subprocess.Popen(
            [sys.executable, "-m", "mavframes", "simulate", "--out", f"udpout:127.0.0.1:{port}",
             "--duration", str(seconds + STEADY_AFTER_S + 5), "--extra-streams"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        time.sleep(STEADY_AFTER_S)
        c0, t0 = _cpu_s(mon.pid), time.monotonic()
        time.sleep(seconds - 1.0)
        c1, t1 = _cpu_s(mon.pid), time.monotonic()
        out, err = mon.communicate(timeout=60)
        ap.terminate()
        ap.communicate(timeout=30)
    share = (c1 - c0) / (t1 - t0)
    received = next((line for line in out.splitlines() if "messages," in line), "")
    total_s = seconds + STEADY_AFTER_S - 2.0
    n = int(received.split(":")[-1].split()[0]) if received else 0
    print(f"monitor summary: {received.strip()}")
    print(f"messages/s received: about {n / total_s:.0f}")
    print(f"monitor CPU over {t1 - t0:.1f} s steady: {100 * share:.1f} % of one core (goal < 10 %)")
    if mon.returncode != 0:
        print("monitor failed:", err[-2000:])
    return share


if __name__ == "__main__":
    sys.exit(0 if main(float(sys.argv[1]) if len(sys.argv) > 1 else 30.0) < 0.10 else 1)
