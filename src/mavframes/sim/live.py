"""The live simulated autopilot: streams over a pymavlink connection in (sped-up) real time.

Any pymavlink connection string works (``udpout:host:port``, ``udpin:host:port``,
``tcpin:host:port``, ``tcp:host:port``, a serial device). With ``udpin`` the autopilot cannot
know where to send until a GCS has sent it something, so it waits for that before the flight
starts. Messages go out MAVLink 2, encoded by pymavlink's ardupilotmega dialect, at flight times
paced by the monotonic clock (``speedup`` times real time); between sends the loop sleeps in
``select`` on the link, so it wakes for what the GCS sends and costs little CPU.
"""

from __future__ import annotations

import signal
import struct
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavframes.sim.autopilot import Autopilot
from mavframes.sim.config import SimConfig

#: Flight time [ms] generated at once; a rate change takes effect from the next message due.
_WINDOW_MS = 100
_POLL_S = 0.05
_TS = struct.Struct(">Q")

DEFAULT_CONNECTION = "udpout:127.0.0.1:14550"


@dataclass
class ServeResult:
    """What :func:`serve` did: frames sent and received per type, the GCS it heard, why it stopped.

    ``stopped_by`` is ``"duration"``, ``"stop_event"`` or ``"interrupt"`` (SIGINT or
    KeyboardInterrupt);
    ``flight_time_s`` the flight time reached; ``rates_hz`` the message rates at the end.
    """

    sent: dict[str, int]
    received: dict[str, int]
    gcs_heartbeats: int
    gcs_sysid: int | None
    flight_time_s: float
    stopped_by: str
    rates_hz: dict[str, float] = field(default_factory=dict)


@contextmanager
def _interrupt_as_stop(interrupted: threading.Event) -> Iterator[None]:
    """In the main thread, turn the first SIGINT into ``interrupted`` (checked between frames).

    A KeyboardInterrupt raised in the middle of a send would leave a frame counted as sent but
    missing from the socket or the ``.tlog``; a flag checked between frames cannot. A second
    SIGINT still raises KeyboardInterrupt, to break out of anything stuck.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handle(signum: int, frame: object) -> None:
        if interrupted.is_set():
            raise KeyboardInterrupt
        interrupted.set()

    previous = signal.signal(signal.SIGINT, handle)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _Stop(Exception):
    def __init__(self, reason: str):
        self.reason = reason


def _open(connection: str, config: SimConfig):
    conn = mavutil.mavlink_connection(
        connection, source_system=config.sysid, source_component=config.compid
    )
    # Parse (and send) with the MAVLink 2 ardupilotmega dialect, without touching pymavlink's
    # process-wide dialect or the MAVLINK20 environment variable.
    conn.mav = mavlink2.MAVLink(conn, srcSystem=config.sysid, srcComponent=config.compid)
    conn.mav.robust_parsing = True
    conn.first_byte = False
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    return conn


def serve(
    connection: str = DEFAULT_CONNECTION,
    config: SimConfig | None = None,
    speedup: float = 1.0,
    duration_s: float | None = None,
    tlog: str | Path | None = None,
    stop_event: threading.Event | None = None,
    extra_streams: bool = False,
) -> ServeResult:
    """Run the simulated autopilot on ``connection`` until stopped.

    Parameters
    ----------
    connection
        pymavlink connection string; ``udpin:`` waits for the GCS to talk first.
    config
        The vehicle (default :class:`SimConfig`); its ``duration_s`` is ignored here.
    speedup
        Flight seconds per real second (> 0).
    duration_s
        Stop after this much flight time [s]; ``None`` runs until ``stop_event`` or Ctrl-C.
    tlog
        Also write every frame sent into this ``.tlog``, stamped with the sim's wall clock
        (``start_unix_s + boot_offset_s + t``, as :func:`~mavframes.sim.tlog.write_tlog` does).
    stop_event
        Set it (from another thread) to stop within about 50 ms.
    extra_streams
        Also send the rest of ArduPlane's stream messages (off by default to keep the link light).

    Returns a :class:`ServeResult`; a KeyboardInterrupt ends the run cleanly (``stopped_by``
    ``"interrupt"``) instead of propagating.
    """
    if not speedup > 0:
        raise ValueError(f"speedup must be positive, got {speedup}")
    config = config if config is not None else SimConfig()
    pilot = Autopilot(config, extra_streams=extra_streams)
    conn = _open(connection, config)
    log = open(tlog, "wb") if tlog is not None else None
    received: dict[str, int] = {}
    end_ms = None if duration_s is None else int(round(duration_s * 1000.0))
    state = {"real0": time.monotonic(), "t_ms": 0, "changed": False}

    def now_ms() -> int:
        return int((time.monotonic() - state["real0"]) * speedup * 1000.0)

    def send(buf: bytes, t_ms: int) -> None:
        conn.write(buf)
        if log is not None:
            log.write(_TS.pack(pilot.wall_us(t_ms)) + buf)

    interrupted = threading.Event()

    def check_stop() -> None:
        if interrupted.is_set():
            raise _Stop("interrupt")
        if stop_event is not None and stop_event.is_set():
            raise _Stop("stop_event")

    def drain(t_ms: int) -> int:
        n = 0
        while True:
            msg = conn.recv_match(blocking=False)
            if msg is None:
                return n
            n += 1
            kind = msg.get_type()
            received[kind] = received.get(kind, 0) + 1
            if kind == "BAD_DATA":
                continue
            before = dict(pilot.rates)
            for reply in pilot.handle(msg, t_ms):
                send(pilot.pack(reply), t_ms)
            if pilot.rates != before:
                state["changed"] = True

    def wait_until(t_ms: int) -> None:
        while True:
            check_stop()
            lag_s = (t_ms - now_ms()) / 1000.0 / speedup
            if lag_s <= 0:
                return
            if conn.select(min(lag_s, _POLL_S)):
                if not drain(max(now_ms(), state["t_ms"])):
                    # readable but no message (a closed TCP peer reads as EOF): do not spin
                    time.sleep(min(lag_s, 0.01))
                if state["changed"]:
                    return

    stopped_by = "duration"
    try:
        with _interrupt_as_stop(interrupted):
            if connection.startswith(("udpin:", "udp:")):  # a UDP server: no peer known yet
                while not drain(0):
                    check_stop()
                    conn.select(_POLL_S)
                state["real0"] = time.monotonic()
            while end_ms is None or state["t_ms"] < end_ms:
                w0 = state["t_ms"]
                w1 = w0 + _WINDOW_MS if end_ms is None else min(w0 + _WINDOW_MS, end_ms)
                state["changed"] = False
                t_due, msgs = pilot.messages(w0, w1)
                resume = w1
                for t, msg in zip(t_due.tolist(), msgs, strict=True):
                    wait_until(t)
                    if state["changed"]:
                        resume = t  # not sent yet: regenerate from here at the new rates
                        break
                    send(pilot.pack(msg), t)
                    w0 = t + 1
                else:
                    wait_until(w1)
                    if state["changed"]:
                        resume = w0  # just after the last frame sent
                state["t_ms"] = resume
                drain(state["t_ms"])
    except _Stop as stop:
        stopped_by = stop.reason
    except KeyboardInterrupt:
        stopped_by = "interrupt"
    finally:
        conn.close()
        if log is not None:
            log.close()
    return ServeResult(
        sent=dict(pilot.sent),
        received=received,
        gcs_heartbeats=pilot.gcs_heartbeats,
        gcs_sysid=pilot.gcs_sysid,
        flight_time_s=state["t_ms"] / 1000.0,
        stopped_by=stopped_by,
        rates_hz=dict(pilot.rates),
    )
