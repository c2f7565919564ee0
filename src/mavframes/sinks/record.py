"""Recording a whole flight read from a log: the scene, the plots and the flags, once."""

from __future__ import annotations

import threading
from collections.abc import Callable

from mavframes.sinks.rerun_flight import log_flight, log_flights
from mavframes.sinks.rerun_open import OpenRecording, StopOnSignals
from mavframes.sinks.style import SceneStyle
from mavframes.tables import Derived, Events, Flag


def serve_until_stopped(stop: threading.Event, say: Callable[[str], None]) -> None:
    """Keep a served recording up (for viewers yet to connect) until ``stop`` is set."""
    say("serving; press Ctrl-C to stop")
    while not stop.wait(0.5):
        pass


def record_flight(
    opened: OpenRecording,
    vehicles: list[Derived],
    flags: dict[str, list[Flag]],
    style: SceneStyle,
    events: Events | None = None,
    *,
    keep_serving: bool = False,
    on_logged: Callable[[int], None] = lambda rows: None,
    say: Callable[[str], None] = lambda line: None,
    interruptible: bool = False,
) -> int:
    """Log every vehicle's table, flags and ``events`` into ``opened``, then flush and close it.

    ``on_logged(rows)`` runs once everything is logged (before serving); with ``keep_serving``
    the recording stays open until SIGINT/SIGTERM. Returns the number of rows logged.
    A signal while logging waits for the logging to end, unless ``interruptible``: then the
    process's own handlers take it (the file commands raise ``KeyboardInterrupt``) and the
    recording is closed with what was logged before it, footer included.
    """
    with _guard(opened, interruptible) as guard:
        rows = log_flight(opened.rec, vehicles, flags, style, events)
        on_logged(rows)
        if keep_serving:
            guard.catch()
            serve_until_stopped(guard.stop, say)
    return rows


def _guard(opened: OpenRecording, interruptible: bool) -> StopOnSignals:
    """The guard around the logging: no handlers of its own while logging if ``interruptible``."""
    return StopOnSignals(opened, signals=()) if interruptible else StopOnSignals(opened)


def record_flights(
    opened: OpenRecording,
    flights: list[tuple[str, list[Derived], dict[str, list[Flag]]]],
    style: SceneStyle,
    events: list[Events | None] | None = None,
    *,
    keep_serving: bool = False,
    on_logged: Callable[[int], None] = lambda rows: None,
    say: Callable[[str], None] = lambda line: None,
    interruptible: bool = False,
) -> int:
    """:func:`record_flight` of several logs, ``(name, vehicles, flags)`` (and each one's
    ``events``): one subtree each
    (``/logs/<name>``, :func:`~mavframes.sinks.rerun_flight.log_flights`)."""
    with _guard(opened, interruptible) as guard:
        rows = log_flights(opened.rec, flights, style, events)
        on_logged(rows)
        if keep_serving:
            guard.catch()
            serve_until_stopped(guard.stop, say)
    return rows
