"""The live pipeline: messages one at a time -> aligned, derived rows -> the live sinks.

:mod:`~mavframes.live.monitor` turns messages into rows (:class:`LiveMonitor`);
:mod:`~mavframes.live.session` feeds those rows to the live logger and runs the one live loop
(:func:`run_live`) that ``live``, ``replay --speed`` and the live ``demo`` share.
"""

from mavframes.live.monitor import (
    BATCH_ROWS,
    BATCH_S,
    COVERING,
    HISTORY,
    MAX_WAIT_S,
    LiveMonitor,
    collect,
)
from mavframes.live.session import LiveSession, run_live

__all__ = [
    "BATCH_ROWS",
    "BATCH_S",
    "COVERING",
    "HISTORY",
    "MAX_WAIT_S",
    "LiveMonitor",
    "LiveSession",
    "collect",
    "run_live",
]
