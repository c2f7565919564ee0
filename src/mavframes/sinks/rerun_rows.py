"""What every row of the Rerun scene shows: one vectorised pass over a Derived table.

Both loggers call :func:`scene_rows` (the replay logger on whole tables, the live logger on
single rows) and only differ in how they send the result. Frames, units and the Rerun
conventions are those of :mod:`~mavframes.sinks.rerun_scene`; in short, each frame entity's
rotation is the quaternion ``(x, y, z, w)`` of ``R_child_from_parent^T`` (child axes in the
parent), positions and arrows are metres in NED, plots are degrees and m/s, NaN = undefined.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavframes import frames
from mavframes.frames.geodetic import geodetic_from_local_ned
from mavframes.sinks import registry
from mavframes.sinks.rerun_scene import ARROWS, MAP_WIND_ARROW_S, SERIES_SOURCES, SceneStyle
from mavframes.tables import WIND_SOURCE_CODE, WIND_SOURCES, Derived, Undefined

F64 = NDArray[np.float64]
BOOL = NDArray[np.bool_]

#: The rotating frames, in the order of :attr:`SceneRows.quats`.
ROTATING = ("v1", "v2", "body", "stability", "wind")


def ns_from_s(t_s: ArrayLike) -> NDArray[np.int64]:
    """Seconds to the integer nanoseconds Rerun's timelines hold (rounded; NaN must be masked)."""
    with np.errstate(invalid="ignore"):
        return np.round(np.asarray(t_s, dtype=np.float64) * 1e9).astype(np.int64)


def chain_quats_xyzw(phi: F64, theta: F64, psi: F64, alpha: F64, beta: F64) -> NDArray[np.float32]:
    """Rerun quaternions ``(5, N, 4)`` (x, y, z, w) of v1, v2, body, stability, wind.

    Each frame's parent-from-child rotation is elementary: what
    :func:`mavframes.frames.quat_from_euler` (the quaternion of ``rot_body_from_ned(phi, theta,
    psi)^T``) gives with the other two angles zero, i.e. ``(cos(a/2), sin(a/2) e_axis)`` with
    ``w >= 0`` (its canonical sign), computed here directly:

    * v1 from vehicle: ``R_v1_from_ned(psi)^T`` -> Euler (0, 0, psi): ``k`` axis;
    * v2 from v1: ``R_v2_from_v1(theta)^T`` -> (0, theta, 0): ``j`` axis;
    * body from v2: ``R_body_from_v2(phi)^T`` -> (phi, 0, 0): ``i`` axis;
    * stability from body: ``R_body_from_stab(alpha)``, which is the elementary ``j`` rotation
      ``R_v2_from_v1(alpha) = R_v2_from_v1(-alpha)^T`` -> (0, -alpha, 0);
    * wind from stability: ``R_wind_from_stab(beta)^T``, an elementary ``k`` rotation like
      ``R_v1_from_ned`` -> (0, 0, beta).

    A NaN angle gives a NaN quaternion.
    """
    psi, theta, phi, alpha, beta = (
        np.asarray(a, dtype=np.float64) for a in (psi, theta, phi, alpha, beta)
    )
    angle = np.stack(np.broadcast_arrays(psi, theta, phi, -alpha, beta))
    half = 0.5 * angle
    w, s = np.cos(half), np.sin(half)
    with np.errstate(invalid="ignore"):
        sign = np.where(w < 0, -1.0, 1.0)
    q = np.zeros(angle.shape + (4,), dtype=np.float32)
    q[..., 3] = sign * w
    for k, axis in enumerate(_CHAIN_AXES):
        q[k, :, axis] = sign[k] * s[k]
    q[np.isnan(angle)] = np.nan
    return q


#: The rotation axis (0 x, 1 y, 2 z) of each of :data:`ROTATING`'s elementary rotations.
_CHAIN_AXES = (2, 1, 0, 1, 2)


def euler_for_drawing(R_body_from_ned: F64) -> tuple[F64, F64, F64]:
    """Roll, pitch, yaw [rad] whose frame chain reproduces ``R_body_from_ned`` exactly.

    Where the Euler angles are undefined (|theta| = 90 deg) only psi -/+ phi is; the drawing
    folds all of it into psi with phi = 0, which gives the same body frame. (The plots keep the
    table's NaN there.)
    """
    R = R_body_from_ned
    phi, theta, psi = frames.euler_from_rot_body_from_ned(R)
    with np.errstate(invalid="ignore"):
        locked = np.isfinite(theta) & ~np.isfinite(psi)
    if locked.any():
        psi = np.where(locked, np.arctan2(-R[..., 1, 0], R[..., 1, 1]), psi)
        phi = np.where(locked, 0.0, phi)
    return phi, theta, psi


@dataclass(frozen=True)
class RowCarry:
    """What a row needs of the row before it (the live logger keeps this between calls)."""

    position_ned: F64 | None = None  # (3,) trail: the previous position, if finite
    wind_source: int | None = None  # ends the previous source's plot line
    air_ok: bool | None = None  # stability/wind triads: shown or hidden before
    event: tuple[int, int] | None = None  # (undefined, wind_source) of the previous row
    lat_lon_deg: F64 | None = None  # (2,) map track: the previous fix, if finite
    angles: dict[str, F64] | None = None  # ANGLE_PLOTS: the previous row's values [deg]


#: Plots of angles that wrap (ψ, χ, χ_c in (-180, 180], wind-from in [0, 360)): a line between
#: two samples more than 180 deg apart is broken (see :func:`wrap_breaks`), not drawn across.
ANGLE_PLOTS = registry.WRAPPING_PANELS


def wrap_breaks(values_deg: F64, previous_deg: F64 | None) -> BOOL:
    """Where an angle series wraps: ``(N, k)`` True where a value is more than 180 deg from the
    one before it (``previous_deg``, ``(k,)``, before row 0; None: no break there).

    The loggers put a NaN just before such a sample (1 ns earlier), which the viewer draws as a
    gap, so the line stops at one edge of the panel and starts again at the other.
    """
    v = np.asarray(values_deg, dtype=np.float64)
    prev = _previous(v, previous_deg, np.nan)
    with np.errstate(invalid="ignore"):
        return np.abs(v - prev) > 180.0


@dataclass
class SceneRows:
    """What each of N rows of one vehicle shows.

    Masks say which rows an entity gets a value at; elsewhere the entity keeps its last value
    (transforms, triad visibility) or gets an empty batch (trail segment, triangle arrows).
    """

    t_boot_s: F64  # (N,) NaN where unknown
    t_unix_s: F64  # (N,)
    position_ned: F64  # (N, 3) [m]
    position_ok: BOOL  # (N,)
    quats: NDArray[np.float32]  # (5, N, 4) xyzw of ROTATING
    attitude_ok: BOOL  # (N,) v1, v2, body defined
    air_ok: BOOL  # (N,) stability and wind frames defined (alpha, beta)
    air_changed: BOOL  # (N,) air_ok differs from the row before (triads to show or hide)
    trail_segment: F64  # (N, 2, 3) previous -> current position [m]
    trail_ok: BOOL  # (N,)
    tri_origin: F64  # (N, 3, 3) per row and arrow (ARROWS order) [m], vehicle frame (NED)
    tri_vector: F64  # (N, 3, 3) [m]
    tri_label_at: F64  # (N, 3, 3) [m]: V_a at its tip, V_w and V_g at their middles
    tri_speed: F64  # (N, 3) [m/s] the labelled magnitudes
    tri_ok: BOOL  # (N, 3)
    scalars: dict[str, F64]  # PlotSpec.key -> (N, len(series)), plots not by source
    source_scalars: dict[str, F64]  # PlotSpec.key -> (N, len(SERIES_SOURCES)), by source
    source_logged: BOOL  # (N, len(SERIES_SOURCES)): the row goes to that source's series
    undefined: NDArray[np.uint32]  # (N,) Undefined flags
    wind_source: NDArray[np.int8]  # (N,) index into WIND_SOURCES
    event: BOOL  # (N,) undefined flags or wind source changed: an event line
    lat_lon_deg: F64  # (N, 2) the aircraft on the map [deg]
    lat_lon_ok: BOOL  # (N,)
    map_segment: F64  # (N, 2, 2) map track: previous -> current fix [deg]
    map_segment_ok: BOOL  # (N,)
    map_wind: F64  # (N, 5, 2) wind arrow at the aircraft: tail, tip, barb, tip, barb [deg]
    map_wind_ok: BOOL  # (N,)
    breaks: dict[str, BOOL]  # ANGLE_PLOTS key -> (N, series or sources): wraps before the row

    def __len__(self) -> int:
        return int(self.t_unix_s.shape[0])

    def carry(self) -> RowCarry:
        """The :class:`RowCarry` for the row after the last one."""
        if len(self) == 0:
            return RowCarry()
        pos = self.position_ned[-1]
        return RowCarry(
            position_ned=pos.copy() if bool(self.position_ok[-1]) else None,
            wind_source=int(self.wind_source[-1]),
            air_ok=bool(self.air_ok[-1]),
            event=(int(self.undefined[-1]), int(self.wind_source[-1])),
            lat_lon_deg=self.lat_lon_deg[-1].copy() if bool(self.lat_lon_ok[-1]) else None,
            angles={k: self.plot_values(k)[-1].copy() for k in ANGLE_PLOTS},
        )

    def plot_values(self, key: str) -> F64:
        """``(N, k)`` values of one plot (its series, or its sources for a by-source plot)."""
        return self.scalars[key] if key in self.scalars else self.source_scalars[key]


def _previous(values: np.ndarray, first: object, fill: object) -> np.ndarray:
    """``values`` shifted down one row, ``first`` (or ``fill`` if None) in row 0."""
    head = np.full((1,) + values.shape[1:], fill if first is None else first, dtype=values.dtype)
    return np.concatenate([head, values[:-1]], axis=0)


def scene_rows(derived: Derived, style: SceneStyle, carry: RowCarry | None = None) -> SceneRows:
    """Every drawn value of a Derived table, vectorised over its N >= 1 rows.

    ``carry`` is the state after the row before the first one (see :class:`RowCarry`): the live
    logger passes it so single rows join up; None starts afresh (no trail segment into the
    first row, which is also an event and shows or hides the air-frame triads).
    """
    c = carry or RowCarry()
    d, a = derived, derived.aligned
    R = np.asarray(d.R_body_from_ned, dtype=np.float64)
    attitude_ok = np.isfinite(R).all(axis=(-2, -1))
    phi, theta, psi = euler_for_drawing(R)
    alpha, beta = np.asarray(d.alpha), np.asarray(d.beta)
    air_ok = attitude_ok & np.isfinite(alpha) & np.isfinite(beta)
    air_changed = air_ok != _previous(air_ok, c.air_ok, not bool(air_ok[0]))

    pos = np.asarray(a.position_ned, dtype=np.float64)
    position_ok = np.isfinite(pos).all(axis=1)
    first = np.full(3, np.nan) if c.position_ned is None else c.position_ned
    prev = _previous(pos, None, np.nan)
    prev[0] = first
    trail_ok = position_ok & np.isfinite(prev).all(axis=1)

    s = float(style.triangle_m_per_mps)
    v_air, wind, v_ground = np.asarray(d.v_air_ned), np.asarray(d.wind_ned), a.v_ground_ned
    ok_air = np.isfinite(v_air).all(axis=1)
    zeros = np.zeros_like(v_air)
    tri_origin = np.stack([zeros, s * v_air, zeros], axis=1)
    tri_vector = s * np.stack([v_air, wind, v_ground], axis=1)
    tri_label_at = np.stack([s * v_air, s * (v_air + 0.5 * wind), 0.5 * s * v_ground], axis=1)
    tri_speed = np.stack([d.airspeed_tas, frames.speed(wind), d.groundspeed_3d], axis=1)
    tri_ok = np.stack(
        [ok_air, ok_air & np.isfinite(wind).all(axis=1), np.isfinite(v_ground).all(axis=1)],
        axis=1,
    )

    src = np.asarray(d.wind_source, dtype=np.int8)
    codes = np.array([WIND_SOURCE_CODE[x] for x in SERIES_SOURCES], dtype=np.int8)
    is_src = src[:, None] == codes[None, :]
    was_src = _previous(src, c.wind_source, -1)[:, None] == codes[None, :]
    # Every plotted value comes from the column registry: one line per column that names a panel.
    scalars = {
        p.key: np.stack([c.plotted(d) for c in registry.panel_columns(p.key)], axis=1)
        for p in registry.PANELS
        if not p.by_wind_source
    }
    source_scalars = {
        p.key: np.where(is_src, registry.BY_NAME[p.source_column].plotted(d)[:, None], np.nan)
        for p in registry.PANELS
        if p.by_wind_source
    }

    lat_lon = np.stack([a.lat_deg, a.lon_deg], axis=1).astype(np.float64)
    lat_lon_ok = np.isfinite(lat_lon).all(axis=1)
    prev_geo = _previous(lat_lon, None, np.nan)
    prev_geo[0] = np.full(2, np.nan) if c.lat_lon_deg is None else c.lat_lon_deg
    map_segment_ok = lat_lon_ok & np.isfinite(prev_geo).all(axis=1)
    map_wind = wind_arrow_lat_lon(lat_lon, wind)
    map_wind_ok = np.isfinite(map_wind).all(axis=(1, 2))

    undefined = np.asarray(d.undefined, dtype=np.uint32)
    key = undefined.astype(np.int64) * 16 + src
    prev_key = None if c.event is None else c.event[0] * 16 + c.event[1]
    event = key != _previous(key, prev_key, -1)
    return SceneRows(
        t_boot_s=np.asarray(a.t_boot_s, dtype=np.float64),
        t_unix_s=np.asarray(a.t_unix_s, dtype=np.float64),
        position_ned=pos,
        position_ok=position_ok,
        quats=chain_quats_xyzw(phi, theta, psi, alpha, beta),
        attitude_ok=attitude_ok,
        air_ok=air_ok,
        air_changed=air_changed,
        trail_segment=np.stack([prev, pos], axis=1),
        trail_ok=trail_ok,
        tri_origin=tri_origin,
        tri_vector=tri_vector,
        tri_label_at=tri_label_at,
        tri_speed=tri_speed,
        tri_ok=tri_ok,
        scalars=scalars,
        source_scalars=source_scalars,
        source_logged=is_src | was_src,
        undefined=undefined,
        wind_source=src,
        event=event,
        lat_lon_deg=lat_lon,
        lat_lon_ok=lat_lon_ok,
        map_segment=np.stack([prev_geo, lat_lon], axis=1),
        map_segment_ok=map_segment_ok,
        map_wind=map_wind,
        map_wind_ok=map_wind_ok,
        breaks={
            k: wrap_breaks(
                scalars[k] if k in scalars else source_scalars[k],
                None if c.angles is None else c.angles.get(k),
            )
            for k in ANGLE_PLOTS
        },
    )


#: The wind arrow's head: barbs this fraction of the shaft long, this far off its direction.
_BARB_FRACTION, _BARB_ANGLE_RAD = 0.25, np.deg2rad(150.0)


def wind_arrow_lat_lon(lat_lon_deg: F64, wind_ned: F64) -> F64:
    """The map's wind arrow of each row: one polyline ``(N, 5, 2)`` of (lat, lon) [deg].

    It starts at the aircraft and points where the air moves (``wind_ned`` is toward), as far
    as it moves in :data:`~mavframes.sinks.rerun_scene.MAP_WIND_ARROW_S`; the head is drawn
    as tip -> barb -> tip -> barb. NaN where the position or the wind is unknown or the wind
    is calm (below 0.1 m/s, where it has no direction).
    """
    w = np.asarray(wind_ned, dtype=np.float64)[:, :2]
    speed = np.hypot(w[:, 0], w[:, 1])
    with np.errstate(invalid="ignore"):
        calm = ~(speed >= 0.1)
    toward = np.arctan2(w[:, 1], w[:, 0])
    shaft = MAP_WIND_ARROW_S * speed
    barb = _BARB_FRACTION * shaft
    left, right = toward + _BARB_ANGLE_RAD, toward - _BARB_ANGLE_RAD
    tip_n, tip_e = shaft * np.cos(toward), shaft * np.sin(toward)
    north = np.stack(
        [0 * shaft, tip_n, tip_n + barb * np.cos(left), tip_n, tip_n + barb * np.cos(right)], 1
    )
    east = np.stack(
        [0 * shaft, tip_e, tip_e + barb * np.sin(left), tip_e, tip_e + barb * np.sin(right)], 1
    )
    lat0, lon0 = lat_lon_deg[:, :1], lat_lon_deg[:, 1:]
    lat, lon = geodetic_from_local_ned(lat0, lon0, north, east)
    out = np.stack([lat, lon], axis=-1)
    out[calm] = np.nan
    return out


def arrow_labels(speeds_mps: F64, ok: BOOL) -> list[str]:
    """``"V_a 21.3 m/s"``-style labels of the defined arrows of a row (or of rows, flattened).

    ``speeds_mps`` and ``ok`` are ``(..., 3)`` in :data:`~mavframes.sinks.rerun_scene.ARROWS`
    order; the labels come out in C order of the ``ok`` entries.
    """
    arrow = np.broadcast_to(np.arange(len(ARROWS)), np.shape(ok))[ok]
    speed = np.asarray(speeds_mps, dtype=np.float64)[ok]
    if speed.size < 64 or not np.isfinite(speed).all() or np.abs(speed).max() > 1e5:
        return [
            f"{ARROWS[a][1]} {v:.1f} m/s"
            for a, v in zip(arrow.tolist(), speed.tolist(), strict=True)
        ]
    # Format each distinct (arrow, speed in tenths of m/s) once: a flight has a few thousand,
    # not one per arrow and row. Away from a tie x.x5, rint(10 v) is what "{:.1f}" prints; the
    # near-ties are formatted one by one, so every label is exactly "{:.1f}"'s.
    scaled = speed * 10.0
    tie = np.abs(scaled - np.floor(scaled) - 0.5) < 1e-6
    tenths = np.rint(scaled).astype(np.int64)
    uniq, inv = np.unique(arrow * 2_000_001 + tenths + 1_000_000, return_inverse=True)
    a, t = np.divmod(uniq, 2_000_001)
    text = [
        f"{ARROWS[i][1]} {(k - 1_000_000) / 10:.1f} m/s"
        for i, k in zip(a.tolist(), t.tolist(), strict=True)
    ]
    out = np.asarray(text, dtype=object)[inv.ravel()]
    for j in np.flatnonzero(tie).tolist():
        out[j] = f"{ARROWS[int(arrow[j])][1]} {speed[j]:.1f} m/s"
    return out.tolist()


def event_text(vehicle_key: str, undefined: int, wind_source: int) -> str:
    """The event line of a row whose undefined flags or wind source changed."""
    why = Undefined.describe(int(undefined)) or "none"
    return f"{vehicle_key}: wind source {WIND_SOURCES[int(wind_source)]}; undefined: {why}"
