"""Replay logger: whole Derived tables to Rerun as columns (``send_columns``), chunk by chunk.

Draws exactly the scene of :mod:`~mavframes.sinks.rerun_scene` with the row values of
:func:`~mavframes.sinks.rerun_rows.scene_rows` (the live logger draws the same from single
rows). Every entity gets one row per attitude sample, except:

* the ``vehicle`` translation (finite position), the ``v1``/``v2``/``body`` rotations (finite
  attitude) and the ``stability``/``wind`` rotations (alpha and beta defined): elsewhere the
  viewer keeps the last one;
* the stability and wind triads: sent where they appear or disappear (zero length, no label);
* the wind plots: each source's series gets its own rows plus one NaN to end its line;
* the map: the aircraft where its position is known (the track segment and the wind arrow
  are empty where undefined, like the trail);
* the event log: one line where the undefined flags or the wind source change.

Rows whose boot clock is unknown are sent on the ``log_time`` timeline only; rows without a
log time are skipped.

Rotations go as quaternions: ``bench/bench_rerun_sink.py`` compares rerun-sdk's conversion of
(N, 3, 3) matrices (a per-row Python loop, two orders of magnitude slower), of (N, 4)
quaternions, and a prebuilt Arrow quaternion column (no faster than rerun-sdk's quaternions for
whole columns, so the archetype's own ``columns`` is used).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from mavframes.sinks.rerun_arrow import geo_strips_array, strips_array, text_array
from mavframes.sinks.rerun_blueprint import default_blueprint
from mavframes.sinks.rerun_rows import (
    ROTATING,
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
    vehicle_keys,
)
from mavframes.tables import Derived, take_rows

#: Default number of rows per ``send_columns`` call, and per pass of the scene's values: the
#: transient memory of a pass is about 2.5 kB per row (the 25 Hz 1-hour bench peaked at
#: 450 MB with 50k rows, 320 MB with 10k), and smaller chunks cost no time.
CHUNK_ROWS = 10_000


class _Times:
    """The time columns of some rows: both timelines, or log_time only."""

    def __init__(self, t_boot_s: np.ndarray, t_unix_s: np.ndarray, boot: bool) -> None:
        self.t_boot_s, self.t_unix_s, self.boot = t_boot_s, t_unix_s, boot
        self._all = self._make(t_boot_s, t_unix_s)

    def _make(self, tb: np.ndarray, tu: np.ndarray, shift_ns: int = 0) -> list[rr.TimeColumn]:
        log_ns = ns_from_s(tu) + shift_ns
        cols = [rr.TimeColumn(TIMELINE_LOG, timestamp=log_ns.astype("datetime64[ns]"))]
        if self.boot:
            boot_ns = ns_from_s(tb) + shift_ns
            cols.insert(0, rr.TimeColumn(TIMELINE_BOOT, duration=boot_ns.astype("timedelta64[ns]")))
        return cols

    def columns(
        self, mask: NDArray[np.bool_] | None = None, shift_ns: int = 0
    ) -> list[rr.TimeColumn]:
        """All rows' time columns, or those of the rows in ``mask`` (``shift_ns`` later)."""
        if shift_ns == 0 and (mask is None or mask.all()):
            return self._all
        if mask is None:
            return self._make(self.t_boot_s, self.t_unix_s, shift_ns)
        return self._make(self.t_boot_s[mask], self.t_unix_s[mask], shift_ns)


def _send_rows(
    rec: rr.RecordingStream,
    p: VehiclePaths,
    rows: SceneRows,
    idx: NDArray[np.intp] | slice,
    times: _Times,
    style: SceneStyle,
    colors: NDArray[np.uint8],
) -> None:
    """Send rows ``idx`` of one vehicle, all on the same timelines (``times``)."""
    m = rows.position_ok[idx]
    if m.any():
        rec.send_columns(
            p.frame_paths["vehicle"],
            indexes=times.columns(m),
            columns=rr.Transform3D.columns(translation=rows.position_ned[idx][m]),
        )
    for k, name in enumerate(ROTATING):
        m = (rows.air_ok if name in AIR_FRAMES else rows.attitude_ok)[idx]
        if m.any():
            rec.send_columns(
                p.frame_paths[name],
                indexes=times.columns(m),
                columns=rr.Transform3D.columns(quaternion=rows.quats[k][idx][m]),
            )

    changed = rows.air_changed[idx]
    if changed.any():
        shown = rows.air_ok[idx][changed]
        for name in AIR_FRAMES:
            tip = np.broadcast_to(label_position(name, style), (int(shown.sum()), 3))
            rec.send_columns(
                p.axes[name],
                indexes=times.columns(changed),
                columns=[
                    *rr.TransformAxes3D.columns(
                        axis_length=np.where(shown, axis_length_m(name, style), 0.0)
                    ),
                    *rr.Points3D.columns(
                        positions=tip, labels=[frame_label(name)] * int(shown.sum())
                    ).partition(shown.astype(np.int32)),
                ],
            )

    m = rows.trail_ok[idx]
    rec.send_columns(
        p.trail,
        indexes=times.columns(),
        columns=rr.LineStrips3D.columns(strips=strips_array(rows.trail_segment[idx][m])).partition(
            m.astype(np.int32)
        ),
    )

    m = rows.lat_lon_ok[idx]
    if m.any():
        rec.send_columns(
            p.map_aircraft,
            indexes=times.columns(m),
            columns=rr.GeoPoints.columns(positions=rows.lat_lon_deg[idx][m]),
        )
    for path, strips, m in (
        (p.map_track, rows.map_segment[idx], rows.map_segment_ok[idx]),
        (p.map_wind, rows.map_wind[idx], rows.map_wind_ok[idx]),
    ):
        rec.send_columns(
            path,
            indexes=times.columns(),
            columns=rr.GeoLineStrings.columns(line_strings=geo_strips_array(strips[m])).partition(
                m.astype(np.int32)
            ),
        )

    ok = rows.tri_ok[idx]
    per_row = ok.sum(axis=1).astype(np.int32)
    tri_colors = np.broadcast_to(colors, ok.shape + (3,))[ok]
    rec.send_columns(
        p.triangle,
        indexes=times.columns(),
        columns=[
            *rr.Arrows3D.columns(
                vectors=rows.tri_vector[idx][ok],
                origins=rows.tri_origin[idx][ok],
                colors=tri_colors,
            ).partition(per_row),
            *rr.Points3D.columns(
                positions=rows.tri_label_at[idx][ok],
                labels=text_array(arrow_labels(rows.tri_speed[idx], ok)),
                colors=tri_colors,
            ).partition(per_row),
        ],
    )

    for key, values in rows.scalars.items():
        rec.send_columns(
            p.plots[key], indexes=times.columns(), columns=rr.Scalars.columns(scalars=values[idx])
        )
    logged = rows.source_logged[idx]
    for key, values in rows.source_scalars.items():
        for j, path in enumerate(p.source_plots[key]):
            m = logged[:, j]
            if m.any():
                rec.send_columns(
                    path,
                    indexes=times.columns(m),
                    columns=rr.Scalars.columns(scalars=values[idx][m, j]),
                )

    for key, breaks in rows.breaks.items():
        _send_breaks(rec, p, key, rows.plot_values(key)[idx], breaks[idx], times)

    ev = rows.event[idx]
    if ev.any():
        texts = [
            event_text(p.key, int(u), int(w))
            for u, w in zip(rows.undefined[idx][ev], rows.wind_source[idx][ev], strict=True)
        ]
        rec.send_columns(
            p.events,
            indexes=times.columns(ev),
            columns=rr.TextLog.columns(text=texts, level=["INFO"] * len(texts)),
        )


def _send_breaks(
    rec: rr.RecordingStream,
    p: VehiclePaths,
    key: str,
    values: NDArray[np.float64],
    breaks: NDArray[np.bool_],
    times: _Times,
) -> None:
    """A NaN 1 ns before each sample where an angle series wraps (the others keep their value
    there), so the line is broken instead of drawn across the panel."""
    wraps = breaks.any(axis=1)
    if not wraps.any():
        return
    gap = np.where(breaks, np.nan, values)
    if key in p.source_plots:
        for j, path in enumerate(p.source_plots[key]):
            m = breaks[:, j]
            if m.any():
                rec.send_columns(
                    path,
                    indexes=times.columns(m, shift_ns=-1),
                    columns=rr.Scalars.columns(scalars=gap[m, j]),
                )
        return
    rec.send_columns(
        p.plots[key],
        indexes=times.columns(wraps, shift_ns=-1),
        columns=rr.Scalars.columns(scalars=gap[wraps]),
    )


def _as_slice(sel: NDArray[np.intp]) -> NDArray[np.intp] | slice:
    """Increasing row numbers ``sel`` as a slice when they are consecutive (the usual case:
    indexing by a slice takes views, where an index array copies every column)."""
    first, last = int(sel[0]), int(sel[-1])
    return slice(first, last + 1) if last - first + 1 == sel.size else sel


class _Backlog:
    """Keeps rerun-sdk's queue to its sinks short between chunks.

    The queue from ``send_columns`` to the encoder and writer threads is unbounded: a writer
    slower than the logging loop (a busy machine) held up to ~90 MB more at the 25 Hz hour. So
    before each chunk after the first, :meth:`wait` flushes what was sent before, which the
    writer has had the time of computing this chunk to finish. A sink that does not drain
    within :data:`FLUSH_WAIT_S` (a stalled viewer) is left to the final flush on close, which
    reports it.
    """

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec, self.stalled = rec, False

    def wait(self) -> None:
        if self.stalled:
            return
        try:
            self.rec.flush(timeout_sec=FLUSH_WAIT_S)
        except RuntimeError:
            self.stalled = True


#: Longest wait for the sinks to drain between two chunks [s] (see :class:`_Backlog`).
FLUSH_WAIT_S = 10.0


def send_scene_rows(
    rec: rr.RecordingStream,
    p: VehiclePaths,
    rows: SceneRows,
    style: SceneStyle,
    colors: NDArray[np.uint8],
    chunk_rows: int = CHUNK_ROWS,
) -> int:
    """Send the rows of one vehicle in chunks; returns how many (those with a log time).

    The replay logger sends whole tables through here.
    """
    finite_log = np.isfinite(rows.t_unix_s)
    finite_boot = np.isfinite(rows.t_boot_s)
    sent = 0
    for start in range(0, len(rows), chunk_rows):
        chunk = np.arange(start, min(start + chunk_rows, len(rows)))
        for boot in (True, False):
            sel = chunk[finite_log[chunk] & (finite_boot[chunk] == boot)]
            if sel.size:
                idx = _as_slice(sel)
                times = _Times(rows.t_boot_s[idx], rows.t_unix_s[idx], boot)
                _send_rows(rec, p, rows, idx, times, style, colors)
                sent += int(sel.size)
    return sent


def log_columns(
    rec: rr.RecordingStream,
    derived_list: Sequence[Derived],
    chunk_rows: int = CHUNK_ROWS,
    *,
    style: SceneStyle | None = None,
    send_blueprint: bool = True,
) -> int:
    """Log whole tables (one per vehicle) to a recording with ``send_columns``.

    Parameters
    ----------
    rec
        The recording (see :func:`~mavframes.sinks.rerun_open.open_recording`).
    derived_list
        One :class:`~mavframes.tables.Derived` per vehicle; each vehicle gets its own subtree
        ``/world/<Vehicle.key>`` and its own series in every plot. (Several tables of one
        vehicle, e.g. the segments of a log, are logged in turn to the same subtree.)
    chunk_rows
        Rows per ``send_columns`` call and per pass of :func:`scene_rows` (bounded memory).
    style
        Sizes of the scene; :class:`~mavframes.sinks.rerun_scene.SceneStyle` defaults if None.
    send_blueprint
        Also send the default layout (:func:`~mavframes.sinks.rerun_blueprint.default_blueprint`)
        as the recording's active and default blueprint.

    Returns
    -------
    int
        Number of rows logged over all tables (rows without a finite log time are skipped).
    """
    if chunk_rows < 1:
        raise ValueError(f"chunk_rows must be at least 1, got {chunk_rows}")
    style = style or SceneStyle()
    keys = vehicle_keys(derived_list)
    log_world(rec)
    for d in {d.vehicle.key: d for d in derived_list}.values():
        log_vehicle_static(rec, d.vehicle, keys.index(d.vehicle.key), style)
    if send_blueprint:
        camera = chase_camera(derived_list[0], style) if derived_list else None
        rec.send_blueprint(default_blueprint(keys, camera), make_active=True, make_default=True)

    logged = 0
    backlog = _Backlog(rec)
    for d in derived_list:
        index = keys.index(d.vehicle.key)
        colors = arrow_colors(index, style)
        # Chunk by chunk, each joined to the one before (as the live logger joins rows), so the
        # drawn values of a whole flight are never all in memory at once.
        carry = None
        for start in range(0, max(len(d), 1), chunk_rows):
            part = take_rows(d, slice(start, start + chunk_rows)) if len(d) > chunk_rows else d
            if len(part) == 0:
                continue
            rows = scene_rows(part, style, carry)
            carry = rows.carry()
            if logged:
                backlog.wait()
            logged += send_scene_rows(rec, paths(d.vehicle), rows, style, colors, chunk_rows)
    return logged
