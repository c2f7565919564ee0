"""A ``.tlog`` played back like a live link: message by message, paced in (scaled) real time."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mavframes.ingest.dialect import load_dialect
from mavframes.ingest.logs.tlog import iter_records

#: A jump of the record clock [s] beyond which the playback does not wait (a gap in the log, or
#: a damaged timestamp): pacing starts again from the next message.
MAX_PACED_GAP_S = 10.0


def paced_messages(
    tlog: str | Path,
    dialect: str,
    speed: float,
    stop: threading.Event,
    start_s: float | None = None,
    end_s: float | None = None,
) -> Iterator[tuple[float, Any]]:
    """``(t_unix_s, message)`` of a tlog, ``speed`` times faster than recorded.

    The records are the ones the decoder keeps (:func:`mavframes.ingest.logs.tlog.iter_records`:
    every valid frame, to the MAVLink specification); each frame becomes a pymavlink message (the
    live path's input). ``t_unix_s`` is the record's own timestamp (the live path treats it as the
    arrival time); setting ``stop`` ends the playback. A record clock that runs back or jumps
    ahead by more than :data:`MAX_PACED_GAP_S` is not waited for. ``start_s`` / ``end_s``:
    only the messages from / to that many seconds after the log's first message.
    """
    mod = load_dialect(dialect)
    mav = mod.MAVLink(None)  # its own parser: pymavlink's process-wide dialect is left alone
    t_log = t_first = wall_first = None
    t_prev = 0.0
    for t_rec, frame in iter_records(tlog, dialect):
        if stop.is_set():
            return
        try:
            msg = mav.decode(bytearray(frame))
        except mod.MAVError:  # a frame pymavlink refuses although its checksum is valid
            continue
        msg._timestamp = t_rec
        t = msg._timestamp
        if t_log is None:
            t_log = t
        if start_s is not None and t < t_log + start_s:
            continue
        if end_s is not None and t > t_log + end_s:
            return
        if t_first is None or not 0.0 <= t - t_prev <= MAX_PACED_GAP_S:
            t_first, wall_first = t, time.monotonic()  # a gap or a damaged time: start again
        t_prev = t
        delay = (t - t_first) / speed - (time.monotonic() - wall_first)
        if delay > 0:
            stop.wait(delay)
        yield t, msg
