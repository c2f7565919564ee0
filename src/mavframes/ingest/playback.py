"""A ``.tlog`` played back like a live link: message by message, paced in (scaled) real time."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from mavframes.ingest.dialect import load_dialect


def _log_reader(tlog: str | Path, dialect: str) -> mavutil.mavlogfile:
    """pymavlink's tlog reader parsing with ``dialect``'s own classes.

    ``mavlink_connection(..., dialect=...)`` would call pymavlink's process-wide
    ``set_dialect``, changing what every other connection in the process parses; instead the
    reader gets its own parser of the dialect module (``pymavlink.dialects.v20.<dialect>``).
    """
    conn = mavutil.mavlogfile(str(tlog), robust_parsing=True)
    conn.mav = load_dialect(dialect).MAVLink(
        conn, srcSystem=conn.source_system, srcComponent=conn.source_component
    )
    conn.mav.robust_parsing = True
    # The v2.0 parser reads MAVLink 1 and 2 frames; without this, pymavlink's first-byte
    # auto-switch would call set_dialect and replace the parser with the global one.
    conn.first_byte = False
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    return conn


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
    conn = _log_reader(tlog, dialect)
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
