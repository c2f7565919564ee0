"""One live run: messages -> :class:`~mavframes.live.monitor.LiveMonitor` -> the live logger.

:func:`run_live` is the live loop, shared by ``live`` (a link), ``replay --speed`` (a paced
log) and the live ``demo`` (the simulator over UDP): it stops on SIGINT/SIGTERM or when the
messages end, flushes what is pending and closes the recording with its footer.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from typing import Any

from mavframes.checks import Flag, check_vehicles
from mavframes.config import Config
from mavframes.live.monitor import MAX_VEHICLES, LiveMonitor, collect
from mavframes.pipeline import enum_names
from mavframes.sinks.record import serve_until_stopped
from mavframes.sinks.rerun_live import LiveLogger
from mavframes.sinks.rerun_open import OpenRecording, StopOnSignals
from mavframes.tables import Derived

#: ``messages(stop)``: the ``(t_recv_unix_s, pymavlink message)`` a run feeds on; it should end
#: soon after ``stop`` is set.
Messages = Callable[[threading.Event], Iterable[tuple[float, Any]]]


class LiveSession:
    """Live rows from messages into the live logger (and kept for the export and the summary)."""

    def __init__(
        self,
        opened: OpenRecording,
        cfg: Config,
        keep_rows: bool = True,
        say: Callable[[str], None] = lambda line: None,
        max_vehicles: int = MAX_VEHICLES,
    ) -> None:
        self.cfg = cfg
        self.say = say
        self._heard: set[str] = set()
        self.monitor = LiveMonitor(
            cfg, cfg.derive, enum_names(cfg.link.dialect), batch_s=cfg.align.live_batch_s,
            max_vehicles=max_vehicles,
        )  # fmt: skip
        self.logger = LiveLogger(opened.rec, style=cfg.view, pace_s=cfg.view.live_delay_s)
        self.rows: list[Derived] = []
        self.keep_rows = keep_rows
        self._finished = False
        self._tables: list[Derived] | None = None

    def _log(self, rows: list[Derived]) -> None:
        for row in rows:
            v = row.vehicle
            if v.key not in self._heard:  # the first rows of a vehicle: say so, once
                self._heard.add(v.key)
                self.say(f"receiving {v.key}: {v.type_name} / {v.autopilot_name}")
            self.logger.log(row)
            if self.keep_rows:
                self.rows.append(row)

    def feed(self, t: float, msg: Any) -> None:
        """Take one message received at ``t`` [s, Unix]; log the rows it completes."""
        self._log(self.monitor.feed(t, msg))
        self.logger.pump(t)

    def finish(self) -> None:
        """Emit and log what is pending (idempotent)."""
        if self._finished:
            return
        self._finished = True
        self._log(self.monitor.flush())
        self.logger.flush()

    def tables(self) -> list[Derived]:
        """The run's rows as one table per vehicle."""
        if self._tables is None:
            self._tables = collect(self.rows) if self.rows else []
        return self._tables

    def flags(self) -> dict[str, list[Flag]]:
        """The cross-check flags of the whole run, per vehicle."""
        return check_vehicles(self.tables(), self.cfg.checks)


def run_live(
    opened: OpenRecording,
    cfg: Config,
    messages: Messages,
    *,
    keep_serving: bool = False,
    on_stop: Callable[[], None] | None = None,
    ready: str | None = None,
    say: Callable[[str], None] = lambda line: None,
    session: LiveSession | None = None,
) -> LiveSession:
    """The live loop: feed ``messages(stop)`` to a :class:`LiveSession` until they end or a
    signal arrives, then flush and close ``opened``.

    ``on_stop`` runs (in a helper thread) as soon as a signal arrives, e.g. to close a link
    blocked in a read. With ``keep_serving`` the recording stays open after the messages end
    until a signal (``--serve``: for viewers yet to connect). ``say`` receives progress lines
    ("receiving sys1_comp1: ..." at a vehicle's first rows) and
    ``ready`` (e.g. "listening on ...") once the signal handlers are in place, so a signal sent
    after that line always ends the run cleanly. ``session``: one made by the caller (e.g. with
    its own vehicle limit), else a default one.
    """
    if session is None:
        session = LiveSession(opened, cfg, say=say)
    with StopOnSignals(opened, before_close=session.finish) as guard:
        if on_stop is not None:
            threading.Thread(target=lambda: (guard.stop.wait(), on_stop()), daemon=True).start()
        if ready is not None:
            say(ready)
        for t, msg in messages(guard.stop):
            session.feed(t, msg)
            if guard.stop.is_set():
                break
        session.finish()
        if keep_serving:
            serve_until_stopped(guard.stop, say)
    return session
