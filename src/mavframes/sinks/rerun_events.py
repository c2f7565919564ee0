"""The flight's story on the timelines: text-log entries and a marker on every plot.

Each row of the :class:`~mavframes.tables.Events` table of a vehicle (flight-mode changes,
arming and disarming, STATUSTEXT) becomes

* an entry in the vehicle's event log (``/events/<vehicle>``), at the level of its
  ``MAV_SEVERITY`` (EMERGENCY .. ERROR -> ``ERROR``, WARNING -> ``WARN``, NOTICE and INFO ->
  ``INFO``, DEBUG -> ``DEBUG``), e.g. ``sys1_comp1: mode AUTO``;
* a marker on every plot panel, ``/plots/<plot>/<vehicle>/events/<group>``: ``modes`` (mode
  changes, arming, disarming: white diamonds) and ``messages`` (STATUSTEXT: small circles),
  drawn on the value the panel's first defined series has at the sample nearest the event.

Events are on both timelines: ``log_time`` always, ``boot_time`` where the events table has a
boot time for them (see :mod:`mavframes.ingest.story`), else ``log_time`` only.

Replay (:func:`log_events`, a whole flight) and the live logger
(:meth:`~mavframes.sinks.rerun_live.LiveLogger.log_events`, events as they come) both draw
through :func:`log_marker_styles`, :func:`panel_values` and :func:`send_events`: one look.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from mavframes.sinks.rerun_rows import SceneRows, ns_from_s, scene_rows
from mavframes.sinks.rerun_scene import (
    PLOT_SPECS,
    PLOTS,
    TIMELINE_BOOT,
    TIMELINE_LOG,
    paths,
    vehicle_rgb,
)
from mavframes.sinks.style import SceneStyle
from mavframes.tables import Derived, Events, concat_rows, take_rows
from mavframes.text import printable

#: Marker groups: event kinds, marker shape, size and colour.
GROUPS: dict[str, tuple[tuple[str, ...], str, float, tuple[int, int, int]]] = {
    "modes": (("mode", "arm", "disarm"), "diamond", 5.0, (255, 255, 255)),
    "messages": (("text",), "circle", 2.5, (200, 200, 120)),
}
#: Rerun text-log level of each MAV_SEVERITY (0 EMERGENCY .. 7 DEBUG).
LEVELS = ("ERROR", "ERROR", "ERROR", "ERROR", "WARN", "INFO", "INFO", "DEBUG")
#: The panels that get markers (plots drawn in another panel share its markers).
PANELS: tuple[str, ...] = tuple(p.key for p in PLOT_SPECS if p.view is None)


def marker_path(plot: str, vehicle_key: str, group: str) -> str:
    """Entity of one group of event markers on one plot, for one vehicle."""
    return f"{PLOTS}/{plot}/{vehicle_key}/events/{group}"


def event_line(vehicle_key: str, kind: str, text: str) -> str:
    """The event-log entry of one event (its text :func:`~mavframes.text.printable`)."""
    text = printable(str(text))
    if kind == "mode":
        return f"{vehicle_key}: mode {text}"
    if kind in ("arm", "disarm"):
        return f"{vehicle_key}: {text}"
    return f"{vehicle_key}: {text}"


def _times(t_boot_s: np.ndarray, t_unix_s: np.ndarray, boot: bool) -> list[rr.TimeColumn]:
    cols = [rr.TimeColumn(TIMELINE_LOG, timestamp=ns_from_s(t_unix_s).astype("datetime64[ns]"))]
    if boot:
        cols.insert(
            0, rr.TimeColumn(TIMELINE_BOOT, duration=ns_from_s(t_boot_s).astype("timedelta64[ns]"))
        )
    return cols


def panel_values(rows: SceneRows, index: np.ndarray | slice = slice(None)) -> dict[str, np.ndarray]:
    """Per panel, the value (plot units) of its first defined series at rows ``index`` of
    ``rows``; NaN where it has none: where an event's marker sits."""
    out: dict[str, np.ndarray] = {}
    for key in PANELS:
        # The panel's own series (by wind source or not), then those drawn in it.
        own = rows.scalars[key] if key in rows.scalars else rows.source_scalars[key]
        drawn_in = [v for k, v in rows.scalars.items() if k.split("/")[0] == key and k != key]
        v = np.concatenate([own[index], *(d[index] for d in drawn_in)], axis=1)
        finite = np.isfinite(v)
        first = np.argmax(finite, axis=1)
        y = v[np.arange(len(v)), first]
        out[key] = np.where(finite.any(axis=1), y, np.nan)
    return out


def log_marker_styles(rec: rr.RecordingStream, vehicle_key: str, index: int) -> None:
    """The static look of one vehicle's event markers (``index``: its rank, for the shade)."""
    for group, (_, marker, size, rgb) in GROUPS.items():
        for plot in PANELS:
            rec.log(
                marker_path(plot, vehicle_key, group),
                rr.SeriesPoints(
                    colors=[vehicle_rgb(rgb, index)],
                    names=[f"{vehicle_key} {group}"],
                    markers=[marker],
                    marker_sizes=[size],
                ),
                static=True,
            )


def send_events(
    rec: rr.RecordingStream,
    vehicle_key: str,
    events: Events,
    values: dict[str, np.ndarray] | None,
) -> None:
    """One vehicle's ``events`` as event-log entries and, where ``values`` (per panel, one
    per event, :func:`panel_values`; None: no samples) is defined, as markers; on both
    timelines where the event has a boot time, else on ``log_time``."""
    boot = np.isfinite(events.t_boot_s)
    for has_boot in (True, False):
        sel = np.flatnonzero(boot == has_boot)
        if sel.size == 0:
            continue
        part = events.take(sel)
        lines = [event_line(vehicle_key, k, t) for k, t in zip(part.kind, part.text, strict=True)]
        levels = [LEVELS[min(int(s), 7)] for s in part.severity]
        rec.send_columns(
            paths(vehicle_key).events,
            indexes=_times(part.t_boot_s, part.t_unix_s, has_boot),
            columns=rr.TextLog.columns(text=lines, level=levels),
        )
        if values is None:
            continue
        for group, (kinds, *_rest) in GROUPS.items():
            m = np.isin(part.kind, kinds)
            for plot in PANELS:
                y = values[plot][sel]
                ok = m & np.isfinite(y)
                if not ok.any():
                    continue
                rec.send_columns(
                    marker_path(plot, vehicle_key, group),
                    indexes=_times(part.t_boot_s[ok], part.t_unix_s[ok], has_boot),
                    columns=rr.Scalars.columns(scalars=y[ok]),
                )


def nearest_row(t_row_s: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Index of the row nearest each time ``t_s`` on the wall clock [s] (``t_row_s`` sorted):
    the first row at or after it unless the one before is strictly closer."""
    after = np.clip(np.searchsorted(t_row_s, t_s), 0, len(t_row_s) - 1)
    before = np.clip(after - 1, 0, len(t_row_s) - 1)
    closer = np.abs(t_row_s[before] - t_s) < np.abs(t_row_s[after] - t_s)
    return np.where(closer, before, after)


def log_events(
    rec: rr.RecordingStream,
    derived: Sequence[Derived],
    events: Events,
    style: SceneStyle | None = None,
) -> int:
    """Log the events of every vehicle in ``derived``; returns how many were logged."""
    style = style or SceneStyle()
    logged = 0
    for index, d in enumerate({d.vehicle.key: d for d in derived}.values()):
        v = d.vehicle
        ev = events.of(v.sysid, v.compid)
        if len(ev) == 0:
            continue
        key = v.key
        log_marker_styles(rec, key, index)
        # The attitude sample nearest each event (on the wall clock, which every row has).
        tables = [t for t in derived if t.vehicle.key == key]
        table = tables[0] if len(tables) == 1 else concat_rows(tables)
        values = None
        if len(table):
            t = table.aligned.t_unix_s
            by_time = np.argsort(t, kind="stable")
            near = by_time[nearest_row(t[by_time], ev.t_unix_s)]
            values = panel_values(scene_rows(take_rows(table, near), style))
        send_events(rec, key, ev, values)
        logged += len(ev)
    return logged
