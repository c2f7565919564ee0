"""A ``.tlog`` played back like a live link: message by message, paced in (scaled) real time."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from pymavlink import mavutil


def paced_messages(
    tlog: str | Path,
    dialect: str,
    speed: float,
    stop: threading.Event,
    start_s: float | None = None,
    end_s: float | None = None,
) -> Iterator[tuple[float, Any]]:
    """``(t_unix_s, message)`` of a tlog read by pymavlink, ``speed`` times faster than recorded.

    ``t_unix_s`` is the record's own timestamp (the live path treats it as the arrival time);
    corrupt frames are skipped; setting ``stop`` ends the playback. ``start_s`` / ``end_s``:
    only the messages from / to that many seconds after the log's first message.
    """
    conn = mavutil.mavlink_connection(str(tlog), dialect=dialect, robust_parsing=True)
    t_log = t_first = wall_first = None
    while not stop.is_set():
        msg = conn.recv_match()
        if msg is None:
            return
        if msg.get_type() == "BAD_DATA":
            continue
        t = msg._timestamp
        if t_log is None:
            t_log = t
        if start_s is not None and t < t_log + start_s:
            continue
        if end_s is not None and t > t_log + end_s:
            return
        if t_first is None:
            t_first, wall_first = t, time.monotonic()
        delay = (t - t_first) / speed - (time.monotonic() - wall_first)
        if delay > 0:
            stop.wait(delay)
        yield t, msg
