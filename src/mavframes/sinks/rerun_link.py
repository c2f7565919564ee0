"""The live link's health in the recording: its loss counters as scalar series and a status text.

Under ``link/``: ``link/losses/<counter>`` (one scalar series per counter of
:meth:`~mavframes.ingest.link.link.LinkStats.losses`: kernel drops, queue overflow, bad CRC,
truncated, bad frames, sequence loss, bad signature, unsigned rejected) and ``link/status`` (a
text entry, WARN when something was lost since the previous entry), on the ``log_time``
timeline only (the link has no boot clock).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import rerun as rr

from mavframes.sinks.rerun_rows import ns_from_s
from mavframes.sinks.rerun_scene import TIMELINE_LOG

LINK_ROOT = "link"


def log_link_status(
    rec: rr.RecordingStream, t_unix_s: float, losses: Mapping[str, int], text: str, warn: bool
) -> None:
    """Log the counters ``losses`` and the status line ``text`` at ``t_unix_s`` [s, Unix]."""
    rec.reset_time()
    rec.set_time(TIMELINE_LOG, timestamp=np.datetime64(int(ns_from_s(t_unix_s)), "ns"))
    for name, value in losses.items():
        rec.log(f"{LINK_ROOT}/losses/{name}", rr.Scalars(float(value)))
    rec.log(f"{LINK_ROOT}/status", rr.TextLog(text, level="WARN" if warn else "INFO"))
    rec.reset_time()
