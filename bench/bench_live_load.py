"""The live link under load: a real ``mavframes live`` on one core, fed over UDP on 127.0.0.1.

A sender (another process, pinned to another core) sends an ArduPlane-like mix for several
vehicles: per vehicle HEARTBEAT 1 Hz, ATTITUDE 25 Hz, GLOBAL_POSITION_INT, LOCAL_POSITION_NED,
VFR_HUD and AOA_SSA 10 Hz, WIND and SCALED_PRESSURE 5 Hz, and ArduPlane's other streams
(RAW_IMU, SERVO_OUTPUT_RAW, SYS_STATUS, ...) filling up to ``--rate`` messages per second in
total, paced in 10 ms ticks. The monitor (``taskset -c CORE``) records to an .rrd and exports.

``--sigstop S`` stops the monitor (SIGSTOP) for S seconds halfway through, then SIGCONT.

Goals: 0 frames lost between the socket and the recording - every frame sent is received (no
kernel drop, no queue overflow, no sequence gap), and every ATTITUDE sent is a row of the export;
and (without ``--sigstop``) rows logged at most ``live_delay_s`` + 50 ms after their arrival at
the 99th percentile (the monitor's own measure, the summary's "rows logged after arrival").
Prints the summary, the counters, the monitor's CPU time and peak RSS, and ``uptime``.

    .venv/bin/python bench/bench_live_load.py --rate 5000 --duration 60 --vehicles 8
    .venv/bin/python bench/bench_live_load.py --rate 2000 --duration 20 --sigstop 2
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil
import pyarrow.parquet as pq

RATES_HZ = {
    "ATTITUDE": 25, "GLOBAL_POSITION_INT": 10, "LOCAL_POSITION_NED": 10, "VFR_HUD": 10,
    "AOA_SSA": 10, "WIND": 5, "SCALED_PRESSURE": 5,
}  # fmt: skip
#: Latency goal: p99 of arrival -> logged <= live_delay_s + this [ms].
LATENCY_MARGIN_MS = 50
FILLERS = ("RAW_IMU", "SERVO_OUTPUT_RAW", "SYS_STATUS", "RC_CHANNELS", "SCALED_IMU2")


def _messages(apm, name: str, t_ms: int):
    m = apm
    if name == "HEARTBEAT":
        return m.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3)
    if name == "ATTITUDE":
        return m.MAVLink_attitude_message(t_ms, 0.1, 0.05, 1.0, 0.01, 0.0, 0.02)
    if name == "GLOBAL_POSITION_INT":
        return m.MAVLink_global_position_int_message(t_ms, 473977000, 85456000, 600000, 100000,
                                                      1500, 800, -50, 9000)  # fmt: skip
    if name == "LOCAL_POSITION_NED":
        return m.MAVLink_local_position_ned_message(t_ms, 10.0, 20.0, -100.0, 15.0, 8.0, -0.5)
    if name == "VFR_HUD":
        return m.MAVLink_vfr_hud_message(21.0, 17.0, 90, 50, 100.0, 0.5)
    if name == "AOA_SSA":
        return m.MAVLink_aoa_ssa_message(t_ms * 1000, 3.0, 0.5)
    if name == "WIND":
        return m.MAVLink_wind_message(270.0, 8.0, 0.0)
    if name == "SCALED_PRESSURE":
        return m.MAVLink_scaled_pressure_message(t_ms, 950.0, 0.5, 1500, 0)
    if name == "RAW_IMU":
        return m.MAVLink_raw_imu_message(t_ms * 1000, 1, 2, 1000, 3, 4, 5, 6, 7, 8, 0, 0)
    if name == "SERVO_OUTPUT_RAW":
        return m.MAVLink_servo_output_raw_message(t_ms * 1000, 0, *([1500] * 8))
    if name == "SYS_STATUS":
        return m.MAVLink_sys_status_message(0, 0, 0, 500, 12000, 100, 90, 0, 0, 0, 0, 0, 0)
    if name == "RC_CHANNELS":
        return m.MAVLink_rc_channels_message(t_ms, 8, *([1500] * 18), 200)
    return m.MAVLink_scaled_imu2_message(t_ms, 1, 2, 1000, 3, 4, 5, 6, 7, 8)


def send(port: int, rate: float, duration_s: float, vehicles: int, out: Path) -> None:
    """The sender (run as a child process): paced ticks of 10 ms; writes what it sent."""
    from pymavlink.dialects.v20 import ardupilotmega as apm

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 * 1024 * 1024)
    mavs = [apm.MAVLink(None, srcSystem=v + 1, srcComponent=1) for v in range(vehicles)]
    wanted_per_s = vehicles * (1 + sum(RATES_HZ.values()))
    filler_hz = max(0.0, (rate - wanted_per_s) / (vehicles * len(FILLERS)))
    plan = {"HEARTBEAT": 1.0, **RATES_HZ, **dict.fromkeys(FILLERS, filler_hz)}
    counts = {k: 0 for k in plan}
    sent = 0
    tick = 0.01
    t0 = time.monotonic()
    owed = {k: 0.0 for k in plan}
    owed["HEARTBEAT"] = 1.0  # a vehicle exists once its HEARTBEAT is heard: send it first
    dest = ("127.0.0.1", port)
    last = 0.0
    while True:
        now = time.monotonic() - t0
        if now >= duration_s:
            break
        t_ms = int(now * 1000)
        step, last = now - last, now  # what is owed follows the clock, not the tick count
        for name, hz in plan.items():
            owed[name] += hz * step
            while owed[name] >= 1.0:
                owed[name] -= 1.0
                for mav in mavs:
                    buf = _messages(apm, name, t_ms).pack(mav)
                    mav.seq = (mav.seq + 1) % 256
                    sock.sendto(buf, dest)
                    sent += 1
                counts[name] += vehicles
        nxt = t0 + (int(now / tick) + 1) * tick
        time.sleep(max(0.0, nxt - time.monotonic()))
    out.write_text(json.dumps({"sent": sent, "counts": counts, "seconds": duration_s}))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rate", type=float, default=5000.0, help="messages per second in total")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--vehicles", type=int, default=8)
    ap.add_argument("--core", type=int, default=1, help="the monitor's core (taskset)")
    ap.add_argument("--sigstop", type=float, default=0.0, help="stop the monitor this long")
    ap.add_argument("--sender", nargs=5, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.sender:
        port, rate, dur, veh, out = a.sender
        send(int(port), float(rate), float(dur), int(veh), Path(out))
        return 0
    exe = Path(sys.executable).parent / "mavframes"
    tmp = Path(tempfile.mkdtemp(prefix="mavframes-load-"))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    mon = subprocess.Popen(
        ["taskset", "-c", str(a.core), str(exe), "live", f"udpin:127.0.0.1:{port}", "--passive",
         "--rrd", str(tmp / "load.rrd"), "--export", str(tmp / "load.parquet"),
         "--max-vehicles", str(max(8, a.vehicles))],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    err_lines: list[str] = []
    ready = threading.Event()

    def read_err() -> None:
        for line in mon.stderr:
            err_lines.append(line)
            if "listening on" in line:
                ready.set()

    threading.Thread(target=read_err, daemon=True).start()
    if not ready.wait(120):
        print("the monitor did not start:", "".join(err_lines))
        return 1
    other = str(1 - a.core if a.core in (0, 1) else 0)
    sent_file = tmp / "sent.json"
    sender = subprocess.Popen(
        ["taskset", "-c", other, sys.executable, __file__, "--sender", str(port), str(a.rate),
         str(a.duration), str(a.vehicles), str(sent_file)]
    )  # fmt: skip
    proc = psutil.Process(mon.pid)
    if a.sigstop > 0:
        time.sleep(a.duration / 2)
        os.kill(mon.pid, signal.SIGSTOP)
        time.sleep(a.sigstop)
        os.kill(mon.pid, signal.SIGCONT)
    sender.wait()
    sent = json.loads(sent_file.read_text())
    # let the monitor finish what is queued: wait until its CPU use drops (it is idle)
    last = -1.0
    while True:
        cpu = sum(proc.cpu_times()[:2])
        if cpu - last < 0.02:
            break
        last = cpu
        time.sleep(1.0)
    cpu_s = sum(proc.cpu_times()[:2])
    rss_mb = proc.memory_info().rss / 1e6
    mon.send_signal(signal.SIGINT)
    out, _ = mon.communicate(timeout=300)
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    summary = next((ln for ln in out.splitlines() if "kernel drops" in ln), "")
    meta = json.loads(pq.read_schema(tmp / "load.parquet").metadata[b"mavframes.link"])
    rows = pq.read_table(tmp / "load.parquet", columns=["sysid"]).num_rows
    att_sent = sent["counts"]["ATTITUDE"]
    print(f"sent {sent['sent']} messages in {a.duration:g} s ({sent['sent'] / a.duration:.0f}"
          f" msg/s), {a.vehicles} vehicles, {att_sent} ATTITUDE")  # fmt: skip
    print(summary)
    latency = next((ln.strip() for ln in out.splitlines() if "logged after arrival" in ln), "")
    print(latency)
    print(
        f"export rows {rows}; losses {meta['losses']}; unread at close"
        f" {meta['unread_at_close']}; receive buffer {meta['rcvbuf_bytes'] / 1e6:.1f} MB"
    )
    print(
        f"monitor CPU {cpu_s:.1f} s ({cpu_s / a.duration * 100:.0f} % of one core over the"
        f" run), RSS {rss_mb:.0f} MB; {load}"
    )
    lost = meta["received"] != sent["sent"] or rows != att_sent
    bad = {k: v for k, v in meta["losses"].items() if v}
    ok = not lost and not bad
    print("goal (0 frames lost between socket and recording):", "met" if ok else "NOT met")
    if a.sigstop > 0:  # rows arriving while it was stopped are late by design
        return 0 if ok else 1
    found = re.search(r"p99 (\d+) ms .*live_delay_s ([\d.]+)", latency)
    if found is None:
        print("goal (latency): NOT met: no rows were logged paced")
        return 1
    p99_ms, goal_ms = int(found[1]), float(found[2]) * 1e3 + LATENCY_MARGIN_MS
    fast = p99_ms <= goal_ms
    print(f"goal (p99 {p99_ms} ms <= live_delay_s + {LATENCY_MARGIN_MS} ms = {goal_ms:.0f} ms):",
          "met" if fast else "NOT met")  # fmt: skip
    return 0 if ok and fast else 1


if __name__ == "__main__":
    raise SystemExit(main())
