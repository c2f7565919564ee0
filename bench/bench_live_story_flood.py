"""A STATUSTEXT flood on the live link: a real ``mavframes live`` fed over UDP on 127.0.0.1.

One vehicle sends HEARTBEAT at 1 Hz (its mode changes every 5 s), ATTITUDE at 25 Hz and
STATUSTEXT at ``--rate`` a second (a hostile or broken sender), paced in 10 ms ticks. The
monitor records to an ``.rrd``. Its RSS is sampled every 0.5 s; at the end the recording is
read back with rerun-sdk.

Goal: the flood costs no memory (RSS grows as with ``--rate 0``, the same flight without it);
the story shows at most the budget (``EVENT_BURST`` at once, ``EVENT_RATE_HZ`` a second) of the
messages, every mode change, and warnings whose counts add up with the shown messages to
every STATUSTEXT read (the summary says how many were still unread at the stop).

    .venv/bin/python bench/bench_live_story_flood.py --rate 5000 --duration 60
    .venv/bin/python bench/bench_live_story_flood.py --rate 0 --duration 60
"""

from __future__ import annotations

import argparse
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil


def send(port: int, rate: float, duration_s: float, counts: dict[str, int]) -> None:
    from pymavlink.dialects.v20 import ardupilotmega as apm

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 * 1024 * 1024)
    mav = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    dest = ("127.0.0.1", port)

    def out(msg) -> None:
        sock.sendto(msg.pack(mav), dest)
        mav.seq = (mav.seq + 1) % 256

    owed = {"hb": 1.0, "att": 0.0, "text": 0.0}
    plan = {"hb": 1.0, "att": 25.0, "text": rate}
    t0 = time.monotonic()
    last = 0.0
    while (now := time.monotonic() - t0) < duration_s:
        t_ms = int(now * 1000)
        step, last = now - last, now
        for name, hz in plan.items():
            owed[name] += hz * step
            while owed[name] >= 1.0:
                owed[name] -= 1.0
                counts[name] += 1
                if name == "hb":
                    mode = (0, 10)[int(now // 5) % 2]  # MANUAL / AUTO every 5 s
                    out(apm.MAVLink_heartbeat_message(1, 3, 1 | 128, mode, 4, 3))
                elif name == "att":
                    out(apm.MAVLink_attitude_message(t_ms, 0.1, 0.0, 1.0, 0, 0, 0))
                else:
                    text = f"flood {counts['text']}".encode()
                    out(apm.MAVLink_statustext_message(6, text, 0, 0))
        time.sleep(max(0.0, t0 + (int(now / 0.01) + 1) * 0.01 - time.monotonic()))
    sock.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rate", type=float, default=5000.0, help="STATUSTEXT a second")
    ap.add_argument("--duration", type=float, default=60.0)
    a = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from mavframes.live.monitor import EVENT_BURST, EVENT_RATE_HZ

    from support.proc import Running
    from support.rrd import Recording

    tmp = Path(tempfile.mkdtemp(prefix="mavframes-flood-"))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    exe = Path(sys.executable).parent / "mavframes"
    mon = Running(
        subprocess.Popen(
            [str(exe), "live", f"udpin:127.0.0.1:{port}", "--passive", "--rrd", str(tmp / "f.rrd")],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
    )  # fmt: skip
    try:
        mon.wait_for("listening on", timeout_s=120)
    except AssertionError as e:
        print("the monitor did not start:", e)
        return 1
    proc = psutil.Process(mon.proc.pid)
    counts = {"hb": 0, "att": 0, "text": 0}
    sender = threading.Thread(target=send, args=(port, a.rate, a.duration, counts))
    t0 = time.monotonic()
    sender.start()
    rss: list[tuple[float, float]] = []
    while sender.is_alive():
        rss.append((time.monotonic() - t0, proc.memory_info().rss / 1e6))
        sender.join(0.5)
    cpu = proc.cpu_times()
    mon.signal(signal.SIGINT)
    out, _ = mon.finish(timeout_s=300)
    events = Recording(tmp / "f.rrd", footer=False).column("/events/sys1_comp1", "TextLog:text")
    texts = [c[0] for c in events.cells]
    shown = sum(1 for t in texts if ": flood " in t)
    notes = [t for t in texts if "messages not shown" in t]
    counted = sum(int(t.split(": ")[1].split()[0]) for t in notes)
    modes = sum(1 for t in texts if ": mode " in t)
    at_10 = next((m for t, m in rss if t >= 10.0), rss[-1][1])
    print(
        f"sent {counts['text']} STATUSTEXT ({counts['text'] / a.duration:.0f}/s), "
        f"{counts['att']} ATTITUDE, {counts['hb']} HEARTBEAT in {a.duration:g} s"
    )
    print(next((ln for ln in out.splitlines() if "messages," in ln), out[-300:]))
    print(
        f"story: {shown} messages shown, {len(notes)} warnings counting {counted} not shown "
        f"(shown + counted = {shown + counted}), {modes} mode changes "
        f"(budget {EVENT_BURST} + {EVENT_RATE_HZ:g}/s)"
    )
    print(f"monitor RSS {at_10:.0f} MB at 10 s, {rss[-1][1]:.0f} MB at the end, peak "
          f"{max(m for _, m in rss):.0f} MB; CPU {cpu.user + cpu.system:.1f} s; "
          f"{Path('/proc/loadavg').read_text().split()[:3]} load")  # fmt: skip
    summary = next((ln for ln in out.splitlines() if "messages," in ln), "")
    unread = (
        int(summary.split(" unread at close")[0].rsplit(", ", 1)[1]) if "unread" in summary else 0
    )
    # what the monitor had not read when it was stopped is neither shown nor counted
    budget = EVENT_BURST + EVENT_RATE_HZ * a.duration + 1
    ok = shown + counted + unread >= counts["text"] >= shown + counted and shown <= budget
    print("goal (bounded, every message shown or counted):", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
