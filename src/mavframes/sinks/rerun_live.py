"""Live logger: Derived rows to Rerun as telemetry arrives.

Draws exactly the scene of :mod:`~mavframes.sinks.rerun_scene` with the row values of
:func:`~mavframes.sinks.rerun_rows.scene_rows`, like the replay logger; only the transport
differs: every row is one ``rec.log`` family at the row's own times (``boot_time``,
``log_time``; never the logger's clock): the six frames of the chain, the trail segment, the wind
triangle and the plots, about fifteen calls; the stability/wind triads and the event log only
when they change. Transforms and scalars go as prebuilt Arrow batches
(:mod:`~mavframes.sinks.rerun_arrow`), the rest through the archetypes.

With ``pace_s > 0`` the per-sample rows are not logged at once but queued, each due at its own
arrival time plus ``pace_s``, and logged by :meth:`LiveLogger.pump` (the caller's loop passes the
receive clock): the live monitor hands over its rows in small batches, and this keeps the viewer
moving one sample at a time, smoothly, a constant ``pace_s`` behind the link. The queue is
ordered by due time across vehicles (a heap), so a row is never held behind another vehicle's
later one.

The flight's story (:meth:`LiveLogger.log_events`: modes, arming, STATUSTEXT, from the live
monitor) is drawn as replay draws it (:mod:`~mavframes.sinks.rerun_events`: the same entries,
markers, entity paths and look): each event waits until the vehicle's row after it is logged,
then goes to the event log and, on the value of the row nearest it (that one or the row
before), onto every plot; a vehicle whose rows stopped gets it :data:`EVENT_WAIT_S` later, on
its last row.

A vehicle seen for the first time gets its static styling and, unless disabled, a new default
blueprint that includes it (its trail needs an entity-specific time range, the camera a target).
The first vehicle's layout is sent at once; vehicles that appear after it are added together,
at most once per :data:`LAYOUT_PERIOD_S` of the receive clock (and at :meth:`LiveLogger.flush`),
so that many vehicles appearing at once cost a few layouts, not one each. A layout lists at most
:data:`LAYOUT_VEHICLES` (those with the latest rows), so vehicles that come and go over a long
run (or a sender inventing them) cannot make it grow without bound.
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass, field

import numpy as np
import pyarrow as pa
import rerun as rr

from mavframes.sinks.rerun_arrow import (
    QUATERNION,
    SCALARS,
    TRANSLATION,
    batch,
    colors_array,
    fixed_list_array,
    geo_strips_array,
    lat_lon_array,
    scalars_batch,
    strips_array,
    text_array,
)
from mavframes.sinks.rerun_blueprint import Camera, default_blueprint
from mavframes.sinks.rerun_events import log_marker_styles, panel_values, send_events
from mavframes.sinks.rerun_rows import (
    ANGLE_PLOTS,
    ROTATING,
    RowCarry,
    SceneRows,
    arrow_labels,
    event_text,
    ns_from_s,
    scene_rows,
)
from mavframes.sinks.rerun_scene import (
    AIR_FRAMES,
    TIMELINE_BOOT,
    TIMELINE_LOG,
    SceneStyle,
    VehiclePaths,
    arrow_colors,
    axis_length_m,
    chase_camera,
    frame_label,
    label_position,
    log_vehicle_static,
    log_world,
    paths,
)
from mavframes.tables import BOOT_CLOCK_REACH_S, Derived, Events, Vehicle, concat_events

_NO_POINTS = np.empty((0, 3), dtype=np.float32)
_STRIPS = rr.LineStrips3D.descriptor_strips()
_GEO_POINTS = rr.GeoPoints.descriptor_positions()
_GEO_STRIPS = rr.GeoLineStrings.descriptor_line_strings()
_VECTORS = rr.Arrows3D.descriptor_vectors()
_ORIGINS = rr.Arrows3D.descriptor_origins()
_ARROW_COLORS = rr.Arrows3D.descriptor_colors()
_POSITIONS = rr.Points3D.descriptor_positions()
_LABELS = rr.Points3D.descriptor_labels()
_POINT_COLORS = rr.Points3D.descriptor_colors()


class LatencyHistogram:
    """Delays [s] in 1 ms bins up to 60 s (the last bin holds the rest): bounded memory."""

    BIN_S = 1e-3
    BINS = 60_000

    def __init__(self) -> None:
        self.counts = np.zeros(self.BINS, dtype=np.int64)
        self.n = 0

    def add(self, delay_s: float) -> None:
        k = min(max(int(delay_s / self.BIN_S), 0), self.BINS - 1)
        self.counts[k] += 1
        self.n += 1

    def quantile(self, q: float) -> float:
        """The delay below which a fraction ``q`` fall [s] (upper bin edge); NaN when empty."""
        if not self.n:
            return float("nan")
        k = int(np.searchsorted(np.cumsum(self.counts), q * self.n))
        return (k + 1) * self.BIN_S


def _newest_s(derived: Derived) -> float:
    """The latest arrival time of ``derived``'s rows [s, Unix]; -inf when it has none."""
    t = derived.aligned.t_unix_s
    t = t[np.isfinite(t)]
    return float(t.max()) if t.size else -np.inf


@dataclass
class _Vehicle:
    index: int
    paths: VehiclePaths
    colors: np.ndarray  # (3, 3) arrow colours
    carry: RowCarry = field(default_factory=RowCarry)
    checks_logged_s: float = -np.inf  # log time of the last cross-check plot values
    last: tuple[SceneRows, int] | None = None  # the row logged last, and the one before
    prev: tuple[SceneRows, int] | None = None
    waiting: Events | None = None  # events waiting for the row after them
    last_t_unix_s: float = -np.inf  # arrival time of its newest row
    markers_styled: bool = False


#: How long [s, receive clock, beyond ``pace_s``] an event waits for its vehicle's next row
#: (the monitor may hold a row until the messages around it come: a quiet link holds it
#: longer); and how many events of vehicles without rows yet are kept (the oldest go first).
EVENT_WAIT_S = BOOT_CLOCK_REACH_S
EARLY_EVENTS = 1000


#: The layout is sent at most this often [s, receive clock] when vehicles appear (Rerun's
#: blueprint is sent whole: one per new vehicle would cost the square of their number).
LAYOUT_PERIOD_S = 1.0
#: The layout lists at most this many vehicles (those with the latest rows): vehicles come and
#: go (an expired one frees its place), and a layout naming every vehicle ever seen would grow
#: without bound. One left out is still drawn; only its trail and map track show less history.
LAYOUT_VEHICLES = 16

#: Live, the cross-check plots (slow quantities: 60 s estimate windows) are logged at most at
#: this rate; everything else, every row.
CHECK_PLOT_HZ = 5.0
CHECK_PLOTS = ("checks", "estimate", "wind_speed/check", "wind_from/check")


@dataclass
class _RowArrays:
    """Arrow arrays of a batch of rows, built once and sliced per row (cheaper per ``log``)."""

    translation: pa.Array
    quats: list[pa.Array]  # per ROTATING frame
    scalars: dict[str, tuple[pa.Array, int]]  # plot -> (flat values, series per row)

    @classmethod
    def of(cls, rows: SceneRows) -> _RowArrays:
        return cls(
            fixed_list_array(rows.position_ned, 3),
            [fixed_list_array(rows.quats[k], 4) for k in range(len(ROTATING))],
            {
                plot: (pa.array(np.ascontiguousarray(v, dtype=np.float64).reshape(-1)), v.shape[1])
                for plot, v in rows.scalars.items()
            },
        )


class LiveLogger:
    """Log Derived rows to a recording as they arrive.

    Parameters
    ----------
    rec
        The recording (see :func:`~mavframes.sinks.rerun_open.open_recording`). Its automatic
        ``log_time``/``log_tick`` timelines are switched off: the rows carry their own times.
    style
        Sizes of the scene; :class:`~mavframes.sinks.rerun_scene.SceneStyle` defaults if None.
    send_blueprint
        Send the default layout whenever a vehicle appears.
    pace_s
        0: log every row at once. Above 0: queue each row until ``pace_s`` after its arrival
        (see :meth:`pump`); :meth:`flush` logs what is still queued (call it before closing).
    """

    def __init__(
        self,
        rec: rr.RecordingStream,
        style: SceneStyle | None = None,
        *,
        send_blueprint: bool = True,
        pace_s: float = 0.0,
        layout_vehicles: int = LAYOUT_VEHICLES,
    ) -> None:
        if pace_s < 0:
            raise ValueError(f"pace_s must be >= 0, got {pace_s}")
        self.pace_s = float(pace_s)
        #: queued rows, a heap of (due [s, Unix], order queued, vehicle, rows, arrays, row)
        self._due: list[tuple[float, int, _Vehicle, SceneRows, _RowArrays, int]] = []
        self._order = itertools.count()
        self.rec = rec
        self.style = style or SceneStyle()
        self.send_blueprint = send_blueprint
        self.layout_vehicles = max(int(layout_vehicles), 1)
        self.rows_logged = 0
        #: Paced rows: how long after its arrival each was logged [s] (wall clock).
        self.latency = LatencyHistogram()
        self._vehicles: dict[str, _Vehicle] = {}
        self._camera: Camera | None = None
        self._layout_due = False  # a vehicle appeared since the last layout sent
        self._layout_next_s = -np.inf  # receive time from which the next may be sent
        #: Layouts (blueprints) sent so far.
        self.layouts_sent = 0
        #: events of vehicles without rows yet; keys of vehicles with events waiting
        self._early: dict[str, Events] = {}
        self._waiting: set[str] = set()
        self.events_logged = 0
        #: events of vehicles that never had a row (not drawn, as in replay)
        self.events_unplaced = 0
        self._air = {
            name: (
                axis_length_m(name, self.style),
                label_position(name, self.style),
                frame_label(name),
            )
            for name in AIR_FRAMES
        }
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        log_world(rec)

    @property
    def vehicle_keys(self) -> list[str]:
        """Keys of the vehicles seen so far, in order of appearance."""
        return list(self._vehicles)

    def _vehicle(self, derived: Derived) -> _Vehicle:
        key = derived.vehicle.key
        v = self._vehicles.get(key)
        if v is None:
            index = len(self._vehicles)
            v = _Vehicle(index=index, paths=paths(key), colors=arrow_colors(index, self.style))
            self._vehicles[key] = v
            v.last_t_unix_s = _newest_s(derived)  # before its layout: it is among the latest
            early = self._early.pop(key, None)
            if early is not None:
                v.waiting = early
                self._waiting.add(key)
            log_vehicle_static(self.rec, derived.vehicle, index, self.style)
            if self.send_blueprint:
                if self._camera is None:
                    self._camera = chase_camera(derived, self.style)
                self._layout_due = True
                self._send_layout(float(derived.aligned.t_unix_s[0]))
        return v

    def layout_keys(self) -> list[str]:
        """The vehicles the layout lists: every one so far, or the :attr:`layout_vehicles`
        with the latest rows; in order of appearance (the camera follows the first)."""
        vehicles = list(self._vehicles.items())
        if len(vehicles) > self.layout_vehicles:
            latest = sorted(vehicles, key=lambda kv: kv[1].last_t_unix_s)[-self.layout_vehicles :]
            vehicles = sorted(latest, key=lambda kv: kv[1].index)
        return [key for key, _ in vehicles]

    def _send_layout(self, now_unix_s: float) -> None:
        """Send the layout (:meth:`layout_keys`) if a vehicle appeared and the period is over."""
        if not self._layout_due or now_unix_s < self._layout_next_s:
            return
        self.rec.send_blueprint(
            default_blueprint(self.layout_keys(), self._camera), make_active=True, make_default=True
        )
        self._layout_due = False
        self.layouts_sent += 1
        if np.isfinite(now_unix_s):
            self._layout_next_s = now_unix_s + LAYOUT_PERIOD_S

    def log(self, derived: Derived) -> None:
        """Log (or, paced, queue) every row of ``derived``, usually one: the newest sample."""
        if len(derived) == 0:
            return
        v = self._vehicle(derived)
        v.last_t_unix_s = max(v.last_t_unix_s, _newest_s(derived))
        rows = scene_rows(derived, self.style, v.carry)
        v.carry = rows.carry()
        arrays = _RowArrays.of(rows)
        if self.pace_s == 0.0:
            for i in range(len(rows)):
                self._log_row(v, rows, arrays, i)
            return
        for i in range(len(rows)):
            due = float(rows.t_unix_s[i]) + self.pace_s
            if due != due:  # no arrival time: never logged (as unpaced), and no heap order
                continue
            heapq.heappush(self._due, (due, next(self._order), v, rows, arrays, i))

    def pump(self, now_unix_s: float) -> None:
        """With ``pace_s``: log the queued rows that are due by ``now_unix_s`` (receive clock).
        Sends the layout of vehicles that appeared, when its period is over."""
        self._send_layout(now_unix_s)
        due = self._due
        while due and due[0][0] <= now_unix_s:
            t_due, _, v, rows, arrays, i = heapq.heappop(due)
            self._log_row(v, rows, arrays, i)
            if np.isfinite(now_unix_s):
                self.latency.add(time.time() - (t_due - self.pace_s))
        if self._waiting:
            late = now_unix_s - self.pace_s - EVENT_WAIT_S
            for key in list(self._waiting):
                v = self._vehicles[key]
                if v.waiting is not None and v.waiting.t_unix_s[0] < late:
                    self._place_events(v, None)

    def flush(self) -> None:
        """Log every queued row (and the layout of every vehicle, if not sent yet), then every
        event still waiting (on its vehicle's last row)."""
        self._layout_next_s = -np.inf
        self.pump(np.inf)
        for key in list(self._waiting):
            self._place_events(self._vehicles[key], None)
        for key in list(self._waiting):  # vehicles whose rows are all still to come: none
            self.events_unplaced += len(self._vehicles[key].waiting or ())
            self._vehicles[key].waiting = None
        self._waiting.clear()
        self.events_unplaced += sum(len(e) for e in self._early.values())
        self._early.clear()

    def log_events(self, events: Events) -> None:
        """Draw the flight's ``events`` (modes, arming, STATUSTEXT; see the module docstring)."""
        senders = zip(events.sysid.tolist(), events.compid.tolist(), strict=True)
        for sysid, compid in dict.fromkeys(senders):
            ev = events.of(sysid, compid)
            key = Vehicle(sysid, compid).key
            v = self._vehicles.get(key)
            if v is None:
                early = concat_events([e for e in (self._early.pop(key, None), ev) if e])
                self._early[key] = early.take(slice(-EARLY_EVENTS, None))
                self.events_unplaced += len(early) - len(self._early[key])
                while sum(len(e) for e in self._early.values()) > EARLY_EVENTS:
                    oldest = next(iter(self._early))
                    self.events_unplaced += len(self._early.pop(oldest))
                continue
            v.waiting = concat_events([e for e in (v.waiting, ev) if e is not None])
            self._waiting.add(key)
            if v.last is not None:  # rows after some of them may be logged already
                self._place_events(v, float(v.last[0].t_unix_s[v.last[1]]))

    def _place_events(self, v: _Vehicle, upto_unix_s: float | None) -> None:
        """Log the waiting events of ``v`` at or before ``upto_unix_s`` (all, if None), each
        marked on the value of the nearer of the last two rows logged (the later one unless the
        earlier is strictly closer, as replay's nearest sample)."""
        w = v.waiting
        if w is None or v.last is None:
            return
        due = np.ones(len(w), bool) if upto_unix_s is None else w.t_unix_s <= upto_unix_s
        if not due.any():
            return
        part, rest = w.take(due), w.take(~due)
        v.waiting = rest if len(rest) else None
        if v.waiting is None:
            self._waiting.discard(v.paths.key)
        rows, i = v.last
        values = panel_values(rows, np.full(len(part), i))
        if v.prev is not None:
            rows_b, i_b = v.prev
            t_b, t_a = float(rows_b.t_unix_s[i_b]), float(rows.t_unix_s[i])
            closer = np.abs(t_b - part.t_unix_s) < np.abs(t_a - part.t_unix_s)
            if closer.any():
                at_b = panel_values(rows_b, np.full(len(part), i_b))
                values = {k: np.where(closer, at_b[k], y) for k, y in values.items()}
        if not v.markers_styled:
            log_marker_styles(self.rec, v.paths.key, v.index)
            v.markers_styled = True
        send_events(self.rec, v.paths.key, part, values)
        self.events_logged += len(part)

    def _log_breaks(
        self, rows: SceneRows, i: int, t_unix: float, t_boot: float, checks: bool, p: VehiclePaths
    ) -> None:
        """Where an angle series wraps at row ``i``: its NaN 1 ns before (as the replay logger)."""
        wraps = [k for k in ANGLE_PLOTS if rows.breaks[k][i].any()]
        wraps = [k for k in wraps if checks or k not in CHECK_PLOTS]
        if not wraps:
            return
        rec = self.rec
        rec.set_time(TIMELINE_LOG, timestamp=np.datetime64(int(ns_from_s(t_unix)) - 1, "ns"))
        if np.isfinite(t_boot):
            rec.set_time(TIMELINE_BOOT, duration=np.timedelta64(int(ns_from_s(t_boot)) - 1, "ns"))
        for key in wraps:
            broken = rows.breaks[key][i]
            gap = np.where(broken, np.nan, rows.plot_values(key)[i])
            if key in p.source_plots:
                for j in np.flatnonzero(broken):
                    rec.log(p.source_plots[key][j], scalars_batch(gap[j]))
            else:
                rec.log(p.plots[key], scalars_batch(gap))
        rec.set_time(TIMELINE_LOG, timestamp=np.datetime64(int(ns_from_s(t_unix)), "ns"))
        if np.isfinite(t_boot):
            rec.set_time(TIMELINE_BOOT, duration=np.timedelta64(int(ns_from_s(t_boot)), "ns"))

    def _log_row(self, v: _Vehicle, rows: SceneRows, arrays: _RowArrays, i: int) -> None:
        rec, p = self.rec, v.paths
        t_unix, t_boot = float(rows.t_unix_s[i]), float(rows.t_boot_s[i])
        if not np.isfinite(t_unix):
            return
        rec.set_time(TIMELINE_LOG, timestamp=np.datetime64(int(ns_from_s(t_unix)), "ns"))
        if np.isfinite(t_boot):
            rec.set_time(TIMELINE_BOOT, duration=np.timedelta64(int(ns_from_s(t_boot)), "ns"))
        else:
            rec.disable_timeline(TIMELINE_BOOT)

        if rows.position_ok[i]:
            rec.log(p.frame_paths["vehicle"], [batch(TRANSLATION, arrays.translation.slice(i, 1))])
        attitude, air = bool(rows.attitude_ok[i]), bool(rows.air_ok[i])
        for k, name in enumerate(ROTATING):
            if air if name in AIR_FRAMES else attitude:
                rec.log(p.frame_paths[name], [batch(QUATERNION, arrays.quats[k].slice(i, 1))])
        if rows.air_changed[i]:
            for name, (length, tip, label) in self._air.items():
                rec.log(
                    p.axes[name],
                    rr.TransformAxes3D.from_fields(axis_length=length if air else 0.0),
                    rr.Points3D.from_fields(
                        positions=[tip] if air else _NO_POINTS, labels=[label] if air else []
                    ),
                )

        segment = rows.trail_segment[i : i + 1] if rows.trail_ok[i] else rows.trail_segment[:0]
        rec.log(p.trail, [batch(_STRIPS, strips_array(segment))])

        if rows.lat_lon_ok[i]:
            rec.log(
                p.map_aircraft, [batch(_GEO_POINTS, lat_lon_array(rows.lat_lon_deg[i : i + 1]))]
            )
        for path, strips, ok in (
            (p.map_track, rows.map_segment, rows.map_segment_ok),
            (p.map_wind, rows.map_wind, rows.map_wind_ok),
        ):
            rec.log(path, [batch(_GEO_STRIPS, geo_strips_array(strips[i : i + int(ok[i])]))])

        ok = rows.tri_ok[i]
        colors = colors_array(v.colors[ok])
        rec.log(
            p.triangle,
            [
                batch(_VECTORS, fixed_list_array(rows.tri_vector[i][ok], 3)),
                batch(_ORIGINS, fixed_list_array(rows.tri_origin[i][ok], 3)),
                batch(_ARROW_COLORS, colors),
                batch(_POSITIONS, fixed_list_array(rows.tri_label_at[i][ok], 3)),
                batch(_LABELS, text_array(arrow_labels(rows.tri_speed[i], ok))),
                batch(_POINT_COLORS, colors),
            ],
        )

        checks = t_unix - v.checks_logged_s >= 1.0 / CHECK_PLOT_HZ
        if checks:
            v.checks_logged_s = t_unix
        self._log_breaks(rows, i, t_unix, t_boot, checks, p)
        for plot, (flat, k) in arrays.scalars.items():
            if checks or plot not in CHECK_PLOTS:
                rec.log(p.plots[plot], [batch(SCALARS, flat.slice(i * k, k))])
        for j in np.flatnonzero(rows.source_logged[i]):
            for plot, values in rows.source_scalars.items():
                rec.log(p.source_plots[plot][j], scalars_batch(values[i, j]))

        if rows.event[i]:
            text = event_text(p.key, int(rows.undefined[i]), int(rows.wind_source[i]))
            rec.log(p.events, rr.TextLog(text, level="INFO"))
        self.rows_logged += 1
        v.prev, v.last = v.last, (rows, i)
        if v.waiting is not None:
            self._place_events(v, t_unix)
