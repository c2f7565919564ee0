"""The Rerun scene of mavframes: entity paths, sizes, colours and static styling.

Both loggers (:mod:`~mavframes.sinks.rerun_columns` for replay, :mod:`~mavframes.sinks.rerun_live`
for live telemetry) draw the same picture from this module and the row values of
:mod:`~mavframes.sinks.rerun_rows`; neither defines a path, a colour or a formula of its own.

Conventions, stated once:

* ``/world`` is logged with :data:`rerun.ViewCoordinates.FRD`: x north, y east, z down, so scene
  coordinates are NED metres relative to the local origin.
* One subtree per vehicle, ``/world/<Vehicle.key>``. The frame chain of Beard & McLain chapter 2
  is an entity hierarchy: ``vehicle`` (translation = position, no rotation) -> ``v1`` (psi) ->
  ``v2`` (theta) -> ``body`` (phi) -> ``stability`` (alpha) -> ``wind`` (beta).
* Rerun's ``Transform3D`` of a child entity maps child coordinates to parent coordinates
  (``p_parent = M p_child``, the active rotation). The project's matrices are passive,
  ``p_child = R_child_from_parent p_parent``, so ``M = R_child_from_parent^T`` and the quaternion
  logged is that of ``R_child_from_parent^T``. Rerun quaternions are ``(x, y, z, w)``; MAVLink's
  and :mod:`mavframes.frames`' are ``(w, x, y, z)``: :mod:`~mavframes.sinks.rerun_rows` is the
  only place that reorders them.
* Each frame's triad is its own entity (``<frame>/axes``), so any of them can be hidden without
  hiding the frames below it.
* ``/map/<Vehicle.key>``: the map's ``track`` (a segment per row, like the trail), ``aircraft``
  (GeoPoints) and ``wind`` (an arrow drawn as a geographic line string, see
  :func:`~mavframes.sinks.rerun_rows.wind_arrow_lat_lon`); latitude and longitude in degrees.
* Plots are in degrees and m/s; an undefined value is logged as NaN, which the 0.41 viewer draws
  as a gap in that series (and leaves the other series of the same entity alone).
* Timelines: :data:`TIMELINE_BOOT` (the autopilot's boot clock, a duration) and
  :data:`TIMELINE_LOG` (the log's wall clock, a timestamp); never the logger's own clock.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from mavframes import frames
from mavframes.sinks import registry
from mavframes.sinks.rerun_aircraft import aircraft_mesh
from mavframes.sinks.style import RGB, SceneStyle
from mavframes.tables import Derived, Vehicle

F64 = NDArray[np.float64]

TIMELINE_BOOT = "boot_time"
TIMELINE_LOG = "log_time"
WORLD = "/world"
PLOTS = "/plots"
EVENTS = "/events"
MAP = "/map"
#: The map's wind arrow shows where the air moves in this many seconds (8 m/s: 240 m).
MAP_WIND_ARROW_S = 30.0
_MAP_TRACK_RGB: RGB = (255, 120, 60)
_MAP_AIRCRAFT_RGB: RGB = (255, 255, 255)


@dataclass(frozen=True)
class FrameSpec:
    """One frame of the chain: entity name under its parent, triad label and relative length.

    The label sits at the tip of the axis ``label_axis`` (0 x, 1 y, 2 z), chosen so the six
    labels spread out: forward (wind, body, v1 at increasing lengths), down (stability, v2) and
    north (vehicle).
    """

    name: str
    label: str
    length: float  # multiple of SceneStyle.axis_length_m
    label_axis: int


#: The frame chain, parent first. The lengths differ so the six coincident triads stay readable.
FRAMES: tuple[FrameSpec, ...] = (
    FrameSpec("vehicle", "vehicle (NED)", 1.9, 0),  # north
    FrameSpec("v1", "v1", 1.65, 0),  # the heading, horizontal
    FrameSpec("v2", "v2", 1.4, 2),  # k^v2: down, tilted by theta
    FrameSpec("body", "body", 1.15, 0),  # i^b: the nose
    FrameSpec("stability", "stability", 0.9, 2),  # k^s
    FrameSpec("wind", "wind", 0.65, 0),  # i^w: along V_a
)
_FRAME_BY_NAME = {f.name: f for f in FRAMES}
#: Frames defined only where alpha and beta are: their triads are logged row by row, with zero
#: length and no label where undefined (a static triad could not be hidden).
AIR_FRAMES = ("stability", "wind")
_LABEL_RADIUS = rr.components.Radius.ui_points(2.0)
_LABEL_RGB: RGB = (230, 230, 230)


@dataclass(frozen=True)
class SeriesSpec:
    """One line of a plot: its name (prefixed with the vehicle key) and look."""

    name: str
    rgb: RGB
    width: float = 1.5


@dataclass(frozen=True)
class PlotSpec:
    """One time-series panel.

    Normally ``/plots/<key>/<vehicle>`` holds one scalar per series. With ``by_wind_source``
    there is one entity per wind source, ``/plots/<key>/<vehicle>/<source>``, with the series
    of that source (``series[j]`` belongs to ``WIND_SOURCES[j + 1]``), logged only while that
    source is in use: the legend lists the sources the flight really had.
    """

    key: str
    title: str
    series: tuple[SeriesSpec, ...]
    by_wind_source: bool = False

    @property
    def view(self) -> str | None:
        """The panel that shows this plot: its own (None) or, for ``"<panel>/<name>"``, that one."""
        return self.key.split("/")[0] if "/" in self.key else None


def _plot_specs() -> tuple[PlotSpec, ...]:
    """The panels and their lines, from the column registry (:mod:`mavframes.sinks.registry`)."""
    specs = []
    for panel in registry.PANELS:
        if panel.by_wind_source:
            lines = registry.source_series(panel)
            series = tuple(SeriesSpec(name, rgb, 2.0) for name, rgb in lines)
        else:
            series = tuple(
                SeriesSpec(c.series.name, c.series.rgb, c.series.width)
                for c in registry.panel_columns(panel.key)
            )
        specs.append(PlotSpec(panel.key, panel.title, series, panel.by_wind_source))
    return tuple(specs)


#: The plots, in the order of the layout. Angles in degrees, speeds in m/s. A key
#: ``"<panel>/<name>"`` is drawn in the panel of ``<panel>`` (see :attr:`PlotSpec.view`).
PLOT_SPECS: tuple[PlotSpec, ...] = _plot_specs()
#: The wind sources that have a series (all but "none"), in the order of PlotSpec.series.
SERIES_SOURCES: tuple[str, ...] = registry.SERIES_SOURCES

#: The wind-triangle arrows, in the order of their instances: name, symbol and the
#: :class:`SceneStyle` field of their colour.
ARROWS: tuple[tuple[str, str, str], ...] = (
    ("v_air", "V_a", "air_rgb"),
    ("wind", "V_w", "wind_rgb"),
    ("v_ground", "V_g", "ground_rgb"),
)


def vehicle_rgb(rgb: RGB, index: int) -> RGB:
    """A colour told apart per vehicle: the base colour for the first, then lighter/darker."""
    k = index % 3
    c = np.asarray(rgb, dtype=np.float64)
    if k == 1:
        c = c + 0.5 * (255.0 - c)
    elif k == 2:
        c = 0.55 * c
    r, g, b = (int(round(x)) for x in c)
    return (r, g, b)


@dataclass(frozen=True)
class VehiclePaths:
    """Every entity path of one vehicle (``key`` is :attr:`Vehicle.key`).

    The wind triangle is one entity (its arrows are instances: hiding it hides all three),
    every triad is one.
    """

    key: str
    root: str = field(init=False)
    trail: str = field(init=False)
    frame_paths: dict[str, str] = field(init=False)  # FrameSpec.name -> its entity path
    axes: dict[str, str] = field(init=False)  # FrameSpec.name -> its triad entity
    aircraft: str = field(init=False)
    triangle: str = field(init=False)  # the wind triangle: three arrows and their labels
    plots: dict[str, str] = field(init=False)  # PlotSpec.key -> entity (or parent, by source)
    source_plots: dict[str, tuple[str, ...]] = field(init=False)  # key -> one per SERIES_SOURCES
    events: str = field(init=False)
    map_track: str = field(init=False)  # the map: track so far (segments), aircraft, wind arrow
    map_aircraft: str = field(init=False)
    map_wind: str = field(init=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        root = f"{WORLD}/{self.key}"
        set_(self, "root", root)
        set_(self, "trail", f"{root}/trail")
        chain: dict[str, str] = {}
        parent = root
        for spec in FRAMES:
            parent = f"{parent}/{spec.name}"
            chain[spec.name] = parent
        set_(self, "frame_paths", chain)
        set_(self, "axes", {name: f"{path}/axes" for name, path in chain.items()})
        set_(self, "aircraft", f"{chain['body']}/aircraft")
        set_(self, "triangle", f"{chain['vehicle']}/wind_triangle")
        plots = {p.key: f"{PLOTS}/{p.key}/{self.key}" for p in PLOT_SPECS}
        set_(self, "plots", plots)
        set_(
            self,
            "source_plots",
            {
                p.key: tuple(f"{plots[p.key]}/{src}" for src in SERIES_SOURCES)
                for p in PLOT_SPECS
                if p.by_wind_source
            },
        )
        set_(self, "events", f"{EVENTS}/{self.key}")
        set_(self, "map_track", f"{MAP}/{self.key}/track")
        set_(self, "map_aircraft", f"{MAP}/{self.key}/aircraft")
        set_(self, "map_wind", f"{MAP}/{self.key}/wind")


def paths(vehicle: Vehicle | str) -> VehiclePaths:
    """The entity paths of a vehicle (or of a vehicle key)."""
    return VehiclePaths(vehicle if isinstance(vehicle, str) else vehicle.key)


# --------------------------------------------------------------------------------------------
# Static styling: logged once per recording (world) and once per vehicle.


def log_world(rec: rr.RecordingStream) -> None:
    """The world root: NED axes (``ViewCoordinates.FRD``), static."""
    rec.log(WORLD, rr.ViewCoordinates.FRD, static=True)


def log_vehicle_static(
    rec: rr.RecordingStream, vehicle: Vehicle, index: int, style: SceneStyle
) -> None:
    """Everything of one vehicle that does not change: triads, aircraft mesh, series styles.

    ``index`` is the vehicle's rank in the recording (its colour shade). Of the stability and
    wind triads only the style is static (see :data:`AIR_FRAMES`).
    """
    p = paths(vehicle)
    for spec in FRAMES:
        if spec.name in AIR_FRAMES:
            rec.log(
                p.axes[spec.name],
                rr.TransformAxes3D.from_fields(show_frame=False),
                rr.Points3D.from_fields(radii=_LABEL_RADIUS, colors=[_LABEL_RGB], show_labels=True),
                static=True,
            )
        else:
            length = axis_length_m(spec.name, style)
            rec.log(
                p.axes[spec.name],
                rr.TransformAxes3D(length, show_frame=False),
                rr.Points3D(
                    positions=[label_position(spec.name, style)],
                    labels=[spec.label],
                    radii=_LABEL_RADIUS,
                    colors=[_LABEL_RGB],
                    show_labels=True,
                ),
                static=True,
            )
    rec.log(p.aircraft, aircraft_mesh(style.span_m), static=True)
    rec.log(
        p.trail,
        rr.LineStrips3D.from_fields(
            colors=[vehicle_rgb(style.trail_rgb, index)],
            radii=rr.components.Radius.ui_points(style.trail_width_ui),
        ),
        static=True,
    )
    rec.log(
        p.triangle,
        rr.Arrows3D.from_fields(radii=rr.components.Radius.ui_points(style.arrow_width_ui)),
        rr.Points3D.from_fields(radii=_LABEL_RADIUS, show_labels=True),
        static=True,
    )
    rec.log(
        p.map_track,
        rr.GeoLineStrings.from_fields(
            colors=[vehicle_rgb(_MAP_TRACK_RGB, index)],
            radii=rr.components.Radius.ui_points(style.trail_width_ui + 0.5),
        ),
        static=True,
    )
    rec.log(
        p.map_aircraft,
        rr.GeoPoints.from_fields(
            colors=[vehicle_rgb(_MAP_AIRCRAFT_RGB, index)],
            radii=rr.components.Radius.ui_points(6.0),
        ),
        static=True,
    )
    rec.log(
        p.map_wind,
        rr.GeoLineStrings.from_fields(
            colors=[vehicle_rgb(style.wind_rgb, index)],
            radii=rr.components.Radius.ui_points(style.arrow_width_ui),
        ),
        static=True,
    )
    for plot in PLOT_SPECS:
        if plot.by_wind_source:
            for path, series in zip(p.source_plots[plot.key], plot.series, strict=True):
                rec.log(path, _series_lines(vehicle.key, index, (series,)), static=True)
        else:
            rec.log(p.plots[plot.key], _series_lines(vehicle.key, index, plot.series), static=True)


def _series_lines(key: str, index: int, series: tuple[SeriesSpec, ...]) -> rr.SeriesLines:
    return rr.SeriesLines(
        names=[f"{key} {s.name}" for s in series],
        colors=[vehicle_rgb(s.rgb, index) for s in series],
        widths=[s.width for s in series],
    )


def arrow_colors(index: int, style: SceneStyle) -> NDArray[np.uint8]:
    """(3, 3) RGB of the V_a, V_w, V_g arrows (and their labels) of the ``index``-th vehicle.

    Logged with every row, not static: the row's batch holds only its defined arrows.
    """
    rgb = [getattr(style, attr) for _, _, attr in ARROWS]
    return np.array([vehicle_rgb(c, index) for c in rgb], dtype=np.uint8)


def axis_length_m(frame: str, style: SceneStyle) -> float:
    """Drawn length [m] of a frame's triad (its :class:`FrameSpec` multiple of the style's)."""
    return _FRAME_BY_NAME[frame].length * style.axis_length_m


def frame_label(frame: str) -> str:
    """The label drawn at the tip of one of a frame's axes (see :class:`FrameSpec`)."""
    return _FRAME_BY_NAME[frame].label


def label_position(frame: str, style: SceneStyle) -> NDArray[np.float64]:
    """Where a frame's label sits, (3,) [m] in that frame's own axes."""
    spec = _FRAME_BY_NAME[frame]
    pos = np.zeros(3)
    pos[spec.label_axis] = axis_length_m(frame, style)
    return pos


#: Direction of the chase camera from the aircraft in heading-aligned axes (x ahead, y right,
#: z down): mostly to the left, a little behind and above, so labels along the nose spread out.
_CAMERA_DIRECTION = np.array([-0.8, -1.5, -0.8]) / np.linalg.norm([-0.8, -1.5, -0.8])


def chase_camera(derived: Derived, style: SceneStyle) -> tuple[F64, F64] | None:
    """Initial eye position and look target [m, NED] behind, left of and above the aircraft.

    Taken at the first row with a finite position and heading; None if there is none.
    """
    a = derived.aligned
    ok = np.flatnonzero(np.isfinite(a.position_ned).all(axis=1) & np.isfinite(a.yaw))
    if ok.size == 0:
        return None
    i = int(ok[0])
    target = np.asarray(a.position_ned[i], dtype=np.float64)
    offset = frames.body_to_ned(frames.rot_v1_from_ned(a.yaw[i]), _CAMERA_DIRECTION)
    return target + style.camera_distance_m * offset, target


def vehicle_keys(derived_list: Sequence[Derived]) -> list[str]:
    """The vehicle keys of some tables, in order, without repeats."""
    return list(dict.fromkeys(d.vehicle.key for d in derived_list))
