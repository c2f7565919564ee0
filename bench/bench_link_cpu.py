"""CPU of a live link receiving a steady message stream (the live path's per-message cost).

Usage: python bench/bench_link_cpu.py [--rate HZ] [--seconds S] [--transport udp|tcp]
       (defaults: 200 messages/s for 10 s over UDP; goal: under 10 % of one core)

A separate sender process (this script with ``--send``) plays an ArduPlane-like stream through
real sockets on 127.0.0.1: ATTITUDE 50 %, VFR_HUD, GLOBAL_POSITION_INT 15 % each, WIND,
SCALED_PRESSURE 10 % each, HEARTBEAT at 1 Hz, one frame per datagram / write. This process runs a
default :class:`~mavframes.ingest.link.link.Link` (heartbeats and stream requests on) and consumes
every message; its CPU time (``resource.getrusage``, user + system) over the wall time is the
figure. Exits 1 when the goal is missed or messages were lost.
"""

from __future__ import annotations

import argparse
import resource
import socket
import subprocess
import sys
import time

GOAL_CPU_FRACTION = 0.10
LOCALHOST = "127.0.0.1"


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind((LOCALHOST, 0))
        return int(s.getsockname()[1])


def send(transport: str, port: int, rate_hz: float, seconds: float) -> None:
    """The autopilot side: ``rate_hz`` frames per second for ``seconds``."""
    from pymavlink.dialects.v20 import ardupilotmega as apm

    mav = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    if transport == "udp":
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

        def out(buf: bytes) -> None:
            sock.sendto(buf, (LOCALHOST, port))
    else:
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind((LOCALHOST, port))
        server.listen(1)
        print("listening", flush=True)
        sock, _ = server.accept()
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        out = sock.sendall
    pattern = ["ATTITUDE"] * 10 + ["VFR_HUD"] * 3 + ["GLOBAL_POSITION_INT"] * 3
    pattern += ["WIND"] * 2 + ["SCALED_PRESSURE"] * 2
    period = 1.0 / rate_hz
    t0 = time.monotonic()
    next_hb = t0
    n = 0
    while True:
        now = time.monotonic()
        if now - t0 >= seconds:
            break
        if now >= next_hb:
            out(mav.heartbeat_encode(1, 3, 0, 0, 4).pack(mav))
            next_hb += 1.0
        kind = pattern[n % len(pattern)]
        t_ms = int((now - t0) * 1000)
        if kind == "ATTITUDE":
            msg = mav.attitude_encode(t_ms, 0.1, 0.05, 1.0, 0.01, 0.02, 0.03)
        elif kind == "VFR_HUD":
            msg = mav.vfr_hud_encode(20.0, 21.0, 90, 50, 100.0, 0.5)
        elif kind == "GLOBAL_POSITION_INT":
            msg = mav.global_position_int_encode(
                t_ms, 473_977_000, 85_456_000, 500_000, 100_000, 2100, -50, 0, 9000
            )
        elif kind == "WIND":
            msg = mav.wind_encode(-90.0, 8.0, 0.0)
        else:
            msg = mav.scaled_pressure_encode(t_ms, 1000.0, 0.5, 2000)
        out(msg.pack(mav))
        mav.seq = (mav.seq + 1) % 256
        n += 1
        time.sleep(max(0.0, t0 + n * period - time.monotonic()))
    print(n, flush=True)
    time.sleep(1.0)  # stay connected until the receiver has stopped


def measure(transport: str, rate_hz: float, seconds: float) -> int:
    from mavframes.ingest.link.link import Link, LinkConfig

    kind = socket.SOCK_DGRAM if transport == "udp" else socket.SOCK_STREAM
    port = _free_port(kind)
    connection = f"udpin:{LOCALHOST}:{port}" if transport == "udp" else f"tcp:{LOCALHOST}:{port}"
    args = [
        sys.executable,
        __file__,
        "--send",
        "--transport",
        transport,
        "--port",
        str(port),
        "--rate",
        str(rate_hz),
        "--seconds",
        str(seconds),
    ]
    sender = None
    link = Link(LinkConfig(connection, reconnect_initial_s=0.05, reconnect_max_s=0.1))
    if transport == "udp":
        link.open()  # bound before the sender starts
        sender = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    else:
        sender = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
        assert sender.stdout is not None and sender.stdout.readline().strip() == "listening"
        link.open()
    counts: dict[str, int] = {}
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    w0 = time.perf_counter()
    for _t, msg in link.messages(duration_s=seconds + 0.5):
        mtype = msg.get_type()
        counts[mtype] = counts.get(mtype, 0) + 1
    wall = time.perf_counter() - w0
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    out, _ = sender.communicate(timeout=10)
    if sender.returncode != 0 or not out.split():
        print(f"the sender failed (exit {sender.returncode})")
        return 1
    sent = int(out.split()[-1])
    link.close()
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    received = sum(counts.values())
    data = received - counts.get("HEARTBEAT", 0)
    fraction = cpu / wall
    print(
        f"transport {transport}: {data} of {sent} data messages (+{counts.get('HEARTBEAT', 0)} "
        f"heartbeats), {data / seconds:.0f} messages/s while the sender ran; {wall:.2f} s measured"
    )
    print(
        f"link CPU {cpu:.3f} s (user {r1.ru_utime - r0.ru_utime:.3f}, system "
        f"{r1.ru_stime - r0.ru_stime:.3f}) = {100 * fraction:.2f} % of one core "
        f"({1e6 * cpu / max(received, 1):.0f} us per message); goal < "
        f"{100 * GOAL_CPU_FRACTION:.0f} %"
    )
    print(f"stats: {link.stats}")
    ok = fraction < GOAL_CPU_FRACTION and data == sent and link.stats.bad_frames == 0
    print("OK" if ok else "GOAL MISSED")
    return 0 if ok else 1


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rate", type=float, default=200.0, help="messages per second")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--transport", choices=("udp", "tcp"), default="udp")
    p.add_argument("--send", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.send:
        send(a.transport, a.port, a.rate, a.seconds)
        return 0
    return measure(a.transport, a.rate, a.seconds)


if __name__ == "__main__":
    sys.exit(main())
