"""One live run: messages -> :class:`~mavframes.live.monitor.LiveMonitor` -> the live logger.

The monitor's rows and its events (modes, arming, STATUSTEXT) go to the live logger as they
come.

:func:`run_live` is the live loop, shared by ``live`` (a link), ``replay --speed`` (a paced
log) and the live ``demo`` (the simulator over UDP): it stops on SIGINT/SIGTERM or when the
messages end, flushes what is pending and closes the recording with its footer.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from mavframes.checks import check_vehicles
from mavframes.config import Config
from mavframes.ingest.vehicles import MAX_VEHICLES
from mavframes.live.growing_rows import GrowingRows
from mavframes.live.monitor import MAX_WAIT_S, LiveMonitor
from mavframes.pipeline import enum_names
from mavframes.sinks.export import ExportStream
from mavframes.sinks.record import serve_until_stopped
from mavframes.sinks.rerun_live import LAYOUT_VEHICLES, LiveLogger
from mavframes.sinks.rerun_open import OpenRecording, StopOnSignals
from mavframes.tables import Derived, Flag, column_paths, concat_rows

T = TypeVar("T")

#: Rows of a vehicle gathered before they become one NumPy chunk (and one export row group):
#: 30 s of a 25 Hz attitude stream.
CHUNK_ROWS = 750

#: Of ``live_delay_s``, what is kept for aligning, deriving and logging a batch and for the
#: receive queue [s]; the rest is the most a row waits in the monitor (:func:`wait_budget_s`).
PROCESSING_S = 0.05
#: Period of the timer that emits and logs the rows due when no message arrives [s].
TICK_S = 0.02


def wait_budget_s(live_delay_s: float) -> float:
    """The most a row waits in the monitor for its bracketing messages and its batch [s]:
    ``live_delay_s`` less :data:`PROCESSING_S` (and :data:`~mavframes.live.monitor.MAX_WAIT_S`
    at most, so the monitor's short history still brackets every row), so that a row is logged
    ``live_delay_s`` after its arrival."""
    return min(max(live_delay_s - PROCESSING_S, 0.0), MAX_WAIT_S)


def _summary_columns(d: Derived) -> tuple[object, ...]:
    a = d.aligned
    return (
        a.t_unix_s, a.t_boot_s, a.segment, a.airspeed_reported, a.gps_course_rad,
        a.gps_groundspeed_mps, a.wind_autopilot_ned, d.groundspeed_3d, d.airspeed_tas, d.alpha,
        d.course, d.wind_source, d.undefined, d.wind_estimate, d.residuals,
    )  # fmt: skip


#: The columns the summary (:func:`mavframes.report.summary`, with the airspeed calibration)
#: and the flags (:func:`mavframes.checks.check`) read: the only ones a live run keeps for the
#: whole flight (dotted names are columns of a sub-table; a sub-table named whole keeps all),
#: read off :class:`~mavframes.tables.Derived`'s fields (:func:`~mavframes.tables.column_paths`).
SUMMARY_COLUMNS: frozenset[str] = column_paths(_summary_columns, Derived)


def compact(table: T, keep: frozenset[str] = SUMMARY_COLUMNS, prefix: str = "") -> T:
    """``table`` with only the ``keep`` columns stored: the others become read-only broadcast
    fills of their shape (NaN, or 0 for integers and booleans) that take no memory."""
    kwargs = {}
    for f in dataclasses.fields(table):
        v, name = getattr(table, f.name), prefix + f.name
        if isinstance(v, np.ndarray) and name not in keep:
            fill = np.array(np.nan if v.dtype.kind == "f" else 0, dtype=v.dtype)
            v = np.broadcast_to(fill, v.shape)
        elif dataclasses.is_dataclass(v) and hasattr(v, "__len__") and name not in keep:
            v = compact(v, keep, name + ".")
        kwargs[f.name] = v
    return type(table)(**kwargs)


#: ``messages(stop)``: the ``(t_recv_unix_s, pymavlink message)`` a run feeds on; it should end
#: soon after ``stop`` is set.
Messages = Callable[[threading.Event], Iterable[tuple[float, Any]]]


class LiveSession:
    """Live rows from messages into the live logger, the export and the summary, in bounded
    memory.

    A row waits in the monitor at most :func:`wait_budget_s` of ``live_delay_s`` (its batch
    included), then in the live logger until ``live_delay_s`` after its arrival. :meth:`tick`
    (on a timer: :func:`run_live`) emits and logs what is due when no message arrives; ``feed``,
    ``tick`` and ``finish`` may be called from different threads.

    Each vehicle's rows are gathered until :data:`CHUNK_ROWS`, then stacked into one table
    (one vehicle per call, after the rows due are logged): written to the ``export`` (an
    :class:`~mavframes.sinks.export.ExportStream`: Parquet row groups on disk) and kept only
    as the :data:`SUMMARY_COLUMNS` (:func:`compact`, about 220 bytes a row), appended to the
    vehicle's :class:`~mavframes.live.growing_rows.GrowingRows` for :meth:`tables` and
    :meth:`flags`.
    """

    def __init__(
        self,
        opened: OpenRecording,
        cfg: Config,
        say: Callable[[str], None] = lambda line: None,
        max_vehicles: int = MAX_VEHICLES,
        export: Path | None = None,
        chunk_rows: int = CHUNK_ROWS,
    ) -> None:
        self.cfg = cfg
        self.say = say
        self._heard: dict[str, None] = {}  # vehicle keys, in the order of their first rows
        wait_s = wait_budget_s(cfg.view.live_delay_s)
        self.monitor = LiveMonitor(
            cfg, cfg.derive, enum_names(cfg.link.dialect), batch_s=cfg.align.live_batch_s,
            max_vehicles=max_vehicles, max_wait_s=wait_s,
        )  # fmt: skip
        self._lock = threading.RLock()
        #: the last message's arrival time [s, Unix] and when it was fed [s, monotonic]
        self._clock: tuple[float, float] | None = None
        self.logger = LiveLogger(
            opened.rec, style=cfg.view, pace_s=cfg.view.live_delay_s,
            layout_vehicles=max(max_vehicles, LAYOUT_VEHICLES),  # those present, and recent ones
        )  # fmt: skip
        self.export = ExportStream(export) if export is not None else None
        #: the signal that ended :func:`run_live` before its messages did (None: they ended)
        self.signum: int | None = None
        self.chunk_rows = chunk_rows
        #: per vehicle key: the rows not yet stacked, and their count
        self.pending: dict[str, tuple[list[Derived], int]] = {}
        #: vehicle keys whose pending rows reached ``chunk_rows``, stacked one per call
        self._full: dict[str, None] = {}
        #: per vehicle key: the compact columns of its stacked rows, the whole flight's
        self.kept: dict[str, GrowingRows[Derived]] = {}
        self._finished = False
        self._tables: list[Derived] | None = None
        self._released = False

    def _log(self, rows: list[Derived]) -> None:
        for row in rows:
            v = row.vehicle
            if v.key not in self._heard:  # the first rows of a vehicle: say so, once
                self._heard[v.key] = None
                self.say(f"receiving {v.key}: {v.type_name} / {v.autopilot_name}")
            self.logger.log(row)
            rows, n = self.pending.get(v.key, ([], 0))
            rows.append(row)
            self.pending[v.key] = (rows, n + len(row))
            if n + len(row) >= self.chunk_rows:
                self._full[v.key] = None

    def _stack(self, key: str) -> None:
        self._full.pop(key, None)
        rows, _ = self.pending.pop(key, ([], 0))
        if not rows:
            return
        chunk = concat_rows(rows)
        if self.export is not None:
            self.export.write(chunk)
        self.kept.setdefault(key, GrowingRows()).append(compact(chunk))

    def _stack_one(self) -> None:
        """Stack one vehicle whose chunk is full, after the logger's pump: vehicles whose
        chunks fill in the same call (the timer emits every vehicle's batch at once) are
        stacked one per call, so that the rows due meanwhile are not held up (8 at once held
        them about 0.1 s)."""
        if self._full:
            self._stack(next(iter(self._full)))

    def feed(self, t: float, msg: Any) -> None:
        """Take one message received at ``t`` [s, Unix]; log the rows it completes."""
        with self._lock:
            self._clock = (t, time.monotonic())
            self._log(self.monitor.feed(t, msg))
            if self.monitor.has_events:  # modes, arming, STATUSTEXT
                self.logger.log_events(self.monitor.take_events())
            self.logger.pump(t)
            self._stack_one()

    def tick(self) -> None:
        """Emit and log the rows due now, on the clock of the arrival times (the last
        message's, moved on by the time since it was fed): vehicle after vehicle, logging the
        rows due after each (vehicles that started together come due together, and their
        batches at once held the rows due meanwhile about 25 ms at 8 vehicles)."""
        with self._lock:
            if self._finished or self._clock is None:
                return
            t, fed = self._clock
            now = t + (time.monotonic() - fed)  # one time for all: the order of first heard
            keys = list(self.monitor.vehicles)
        for key in keys:
            with self._lock:
                if self._finished:
                    return
                self._log(self.monitor.tick(now, key))
                self.logger.pump(now)
        with self._lock:
            if not self._finished:
                self._stack_one()

    def finish(self) -> None:
        """Emit and log what is pending (idempotent)."""
        with self._lock:
            if self._finished:
                return
            self._finished = True
            self._log(self.monitor.flush())
            self.logger.log_events(self.monitor.take_events())
            for key in list(self.pending):
                self._stack(key)
            self.logger.flush()

    def tables(self) -> list[Derived]:
        """The run's rows as one table per vehicle (the :data:`SUMMARY_COLUMNS`; the others
        are fills), vehicles in the order first heard. Not after :meth:`write_export`."""
        if self._released:
            raise RuntimeError("the run's kept rows were let go by write_export")
        if self._tables is None:
            self.finish()
            self._tables = [self.kept[key].table() for key in self._heard if key in self.kept]
        return self._tables

    def write_export(self, metadata: dict[str, str] | None = None) -> tuple[int, int]:
        """Complete the export (rows, columns); raises ``ExportError`` (one line).

        The run's last step: the kept rows (:meth:`tables`, for the summary and the flags) are
        let go first, so their memory is back before the export's parts are copied.
        """
        assert self.export is not None
        self.finish()
        self._released = True
        self._tables = None
        self.kept.clear()
        return self.export.finish(metadata)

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
        with Ticker(session.tick, TICK_S):
            for t, msg in messages(guard.stop):
                session.feed(t, msg)
                if guard.stop.is_set():
                    break
            session.finish()
        session.signum = guard.signum if guard.stop.is_set() else None
        if keep_serving:
            serve_until_stopped(guard.stop, say)
    return session


class Ticker:
    """``with Ticker(fn, period_s):`` calls ``fn()`` every ``period_s`` in a thread until the
    block ends; an exception ``fn`` raised stops the calls and is raised again at the end."""

    def __init__(self, fn: Callable[[], None], period_s: float) -> None:
        self.fn, self.period_s = fn, float(period_s)
        self._done = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="mavframes-tick", daemon=True)

    def _run(self) -> None:
        while not self._done.wait(self.period_s):
            try:
                self.fn()
            except BaseException as e:  # raised again by the thread that owns the block
                self._error = e
                return

    def __enter__(self) -> Ticker:
        self._thread.start()
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        self._done.set()
        self._thread.join()
        if self._error is not None and exc_type is None:
            raise self._error
