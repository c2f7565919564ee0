"""A whole flight into a recording: the scene, the plots, the cross-check flags and the layout.

What ``mavframes replay`` and ``demo`` (through :func:`mavframes.sinks.record.record_flight`)
and the Rerun data loader (:mod:`mavframes.rerun_loader`) send for one log:
:func:`~mavframes.sinks.rerun_columns.log_columns` (scene, map and plots, with the default
layout), :func:`~mavframes.sinks.rerun_flags.log_flags` (the flags of :mod:`mavframes.checks`)
and :func:`~mavframes.sinks.rerun_events.log_events` (the flight's story).

:func:`log_flight_prefixed` puts every entity under a prefix (the loader's
``--entity-path-prefix``): the flight is recorded to a scratch file, its chunks are re-sent with
the prefix in front of their entity paths (``Chunk.with_entity_path``), and the layout is built
for the prefixed paths.
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import rerun as rr

from mavframes.sinks.rerun_blueprint import default_blueprint
from mavframes.sinks.rerun_columns import log_columns
from mavframes.sinks.rerun_events import log_events
from mavframes.sinks.rerun_flags import log_flags
from mavframes.sinks.rerun_scene import chase_camera, vehicle_keys
from mavframes.sinks.style import SceneStyle
from mavframes.tables import Derived, Events, Flag


def log_flight(
    rec: rr.RecordingStream,
    derived: Sequence[Derived],
    flags: Mapping[str, Sequence[Flag]],
    style: SceneStyle | None = None,
    events: Events | None = None,
    *,
    send_blueprint: bool = True,
) -> int:
    """Log one flight's tables, flags, events (modes, arming, STATUSTEXT; see
    :mod:`~mavframes.sinks.rerun_events`) and (``send_blueprint``) layout; returns the rows."""
    rows = log_columns(rec, derived, style=style, send_blueprint=send_blueprint)
    log_flags(rec, derived, flags)
    if events is not None:
        log_events(rec, derived, events, style)
    return rows


def log_flight_prefixed(
    rec: rr.RecordingStream,
    derived: Sequence[Derived],
    flags: Mapping[str, Sequence[Flag]],
    prefix: str,
    style: SceneStyle | None = None,
    events: Events | None = None,
) -> int:
    """:func:`log_flight` with every entity path under ``prefix`` (e.g. ``"/flights/a"``)."""
    from rerun.chunk import RrdReader

    prefix = "/" + prefix.strip("/") if prefix.strip("/") else ""
    style = style or SceneStyle()
    with tempfile.TemporaryDirectory(prefix="mavframes-") as tmp:
        scratch = Path(tmp) / "flight.rrd"
        inner = rr.RecordingStream("mavframes-scratch")
        inner.set_log_time_enabled(False)
        inner.set_log_tick_enabled(False)
        inner.save(str(scratch))
        rows = log_flight(inner, derived, flags, style, events, send_blueprint=False)
        inner.flush()
        inner.disconnect()
        reader = RrdReader(scratch)
        chunks = (
            c.with_entity_path(prefix + (c.entity_path if c.entity_path != "/" else ""))
            for c in reader.stream()
        )
        rr.send_chunks(chunks, recording=rec)
    camera = chase_camera(derived[0], style) if derived else None
    rec.send_blueprint(
        default_blueprint(vehicle_keys(derived), camera, prefix=prefix),
        make_active=True,
        make_default=True,
    )
    return rows


def entity_name(label: str) -> str:
    """``label`` (a log's file name) as one entity-path part: letters, digits, ``-_.`` kept."""
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", label) or "_"


def log_flights(
    rec: rr.RecordingStream,
    flights: Sequence[tuple[str, Sequence[Derived], Mapping[str, Sequence[Flag]]]],
    style: SceneStyle | None = None,
    events: Sequence[Events | None] | None = None,
) -> int:
    """Several logs into one recording, one subtree each: ``/logs/<name>/...``.

    ``flights`` are ``(name, derived, flags)``, ``events`` each one's story (or None); the
    layout has one tab per log, each the default layout of that log's subtree. Returns the rows
    logged.
    """
    import rerun.blueprint as rrb

    style = style or SceneStyle()
    rows, tabs = 0, []
    stories = list(events) if events is not None else [None] * len(flights)
    for (name, derived, flags), story in zip(flights, stories, strict=True):
        prefix = f"/logs/{entity_name(name)}"
        rows += log_flight_prefixed(rec, derived, flags, prefix, style, story)
        camera = chase_camera(derived[0], style) if derived else None
        root = default_blueprint(vehicle_keys(derived), camera, prefix=prefix).root_container
        root.name = name
        tabs.append(root)
    first = default_blueprint()
    rec.send_blueprint(
        rrb.Blueprint(
            rrb.Tabs(*tabs),
            rrb.TimePanel(state="collapsed"),
            rrb.SelectionPanel(state="collapsed"),
            rrb.BlueprintPanel(state="collapsed"),
            auto_layout=first.auto_layout,
            auto_views=first.auto_views,
        ),
        make_active=True,
        make_default=True,
    )
    return rows
