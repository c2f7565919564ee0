"""Telemetry faults made to order: a tlog re-encoded message by message with some changed.

Real autopilots fail in ordinary ways (a blocked pitot, a wind sent with the wrong sense, a
dropped stream); these helpers make such logs out of a clean simulated one, with pymavlink's
own parser and encoder, so the cross-checks can be held to faults whose time span is known.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as apm


def rewrite_tlog(src: Path, dst: Path, edit: Callable[[float, Any], Any | None]) -> Path:
    """Copy ``src`` to ``dst``; ``edit(t_unix_s, msg)`` returns the message to write or None."""
    conn = mavutil.mavlink_connection(str(src), dialect="ardupilotmega")
    mav = apm.MAVLink(None)
    with open(dst, "wb") as out:
        while (msg := conn.recv_match()) is not None:
            if msg.get_type() == "BAD_DATA":
                continue
            t = msg._timestamp
            new = edit(t, msg)
            if new is None:
                continue
            mav.srcSystem, mav.srcComponent = msg.get_srcSystem(), msg.get_srcComponent()
            out.write(struct.pack(">Q", round(t * 1e6)) + new.pack(mav))
    return dst
