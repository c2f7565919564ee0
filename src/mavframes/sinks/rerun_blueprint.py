"""The default layout of a mavframes recording: the 3D frames beside the plot panels.

The blueprint travels inside the recording (the loggers send it with ``send_blueprint``), so
``rerun flight.rrd`` opens on it. Its parts:

* a 3D view of ``/world`` (NED, see :mod:`~mavframes.sinks.rerun_scene`) whose camera follows
  the first vehicle's aircraft; each vehicle's trail shows its whole history up to the time
  cursor (a per-entity visible time range on both timelines), everything else its latest value;
* below it a map of ``/map`` (:func:`map_view`): the track so far (the same visible time
  range), the aircraft and its wind arrow;
* one time-series view per :data:`~mavframes.sinks.rerun_scene.PLOT_SPECS` entry, each showing
  that plot of every vehicle, all on the shared timeline;
* a text log of the events (wind source and undefined-flag changes) with their reasons.

It depends on the vehicle keys (the trail overrides and the camera need entity paths), so the
live logger sends it again when a vehicle first appears.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun.blueprint as rrb
from numpy.typing import NDArray

from mavframes.sinks.rerun_scene import (
    EVENTS,
    MAP,
    PLOT_SPECS,
    PLOTS,
    TIMELINE_BOOT,
    TIMELINE_LOG,
    WORLD,
    paths,
)


def _whole_history() -> rrb.VisibleTimeRanges:
    """From the start of the recording to the time cursor, on both timelines."""
    return rrb.VisibleTimeRanges(
        [
            rrb.VisibleTimeRange(
                timeline,
                start=rrb.TimeRangeBoundary.infinite(),
                end=rrb.TimeRangeBoundary.cursor_relative(),
            )
            for timeline in (TIMELINE_BOOT, TIMELINE_LOG)
        ]
    )


def _whole_recording() -> rrb.VisibleTimeRanges:
    """The whole recording on both timelines (plots show the flight, the cursor marks now)."""
    return rrb.VisibleTimeRanges(
        [
            rrb.VisibleTimeRange(
                timeline,
                start=rrb.TimeRangeBoundary.infinite(),
                end=rrb.TimeRangeBoundary.infinite(),
            )
            for timeline in (TIMELINE_BOOT, TIMELINE_LOG)
        ]
    )


#: The map's zoom level (web-map tiles: at 15 the view spans about 2 km, a small UAV's field).
MAP_ZOOM = 15.0

Camera = tuple[NDArray[np.float64], NDArray[np.float64]]  # eye position, look target [m, NED]


def scene_view(
    vehicle_keys: Sequence[str], camera: Camera | None = None, prefix: str = ""
) -> rrb.Spatial3DView:
    """The 3D view of ``/world``: frames, aircraft, wind triangle and trails.

    The orbital camera follows the first vehicle's aircraft (Rerun tracks an entity with
    something drawn, so the mesh rather than the bare ``vehicle`` frame), starting from
    ``camera`` (see :func:`~mavframes.sinks.rerun_scene.chase_camera`); up is -z (NED).
    ``prefix`` is put in front of every entity path (``"/flights/a"``; ``""``: none).
    """
    keys = list(vehicle_keys)
    eye = None
    if keys:
        position, target = camera if camera is not None else (None, None)
        eye = rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=position,
            look_target=target,
            eye_up=[0.0, 0.0, -1.0],
            tracking_entity=prefix + paths(keys[0]).aircraft,
        )
    return rrb.Spatial3DView(
        name="Frames (NED)",
        origin=prefix + WORLD,
        contents=[f"{prefix}{WORLD}/**"],
        overrides={prefix + paths(k).trail: _whole_history() for k in keys},
        eye_controls=eye,
    )


def map_view(vehicle_keys: Sequence[str], prefix: str = "") -> rrb.MapView:
    """The map of ``/map``: each vehicle's track up to the time cursor, the aircraft where it
    is now, and the wind arrow at it (where the air moves in
    :data:`~mavframes.sinks.rerun_scene.MAP_WIND_ARROW_S`)."""
    return rrb.MapView(
        name="Map",
        origin=prefix + MAP,
        contents=[f"{prefix}{MAP}/**"],
        overrides={prefix + paths(k).map_track: _whole_history() for k in vehicle_keys},
        zoom=MAP_ZOOM,
        background=rrb.MapProvider.OpenStreetMap,
    )


def plot_views(prefix: str = "") -> list[rrb.TimeSeriesView]:
    """One time-series view per plot; each shows that plot of every vehicle."""
    return [
        rrb.TimeSeriesView(
            name=spec.title,
            origin=f"{prefix}{PLOTS}/{spec.key}",
            contents=[f"{prefix}{PLOTS}/{spec.key}/**"],
            # Off by default: with up to six series a legend covers a third of a small panel;
            # the title names the series, hovering a line names it, the view's panel shows it.
            plot_legend=rrb.PlotLegend(visible=False),
            time_ranges=_whole_recording(),
            axis_x=rrb.TimeAxis(
                view_range=rrb.TimeRange(
                    start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
                ),
            ),
        )
        for spec in PLOT_SPECS
        if spec.view is None
    ]


def default_blueprint(
    vehicle_keys: Sequence[str] = (), camera: Camera | None = None, prefix: str = ""
) -> rrb.Blueprint:
    """The layout: the 3D view (left) beside a grid of the plots and the event log (right).

    ``prefix``: every entity of the recording is under it (see :func:`scene_view`).
    """
    plots: list[rrb.View] = [*plot_views(prefix)]
    events = prefix + EVENTS
    plots.append(rrb.TextLogView(name="Events", origin=events, contents=[f"{events}/**"]))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                scene_view(vehicle_keys, camera, prefix),
                map_view(vehicle_keys, prefix),
                row_shares=[3, 2],
            ),
            rrb.Grid(*plots, grid_columns=2),
            column_shares=[5, 4],
        ),
        rrb.TimePanel(timeline=TIMELINE_BOOT, state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_layout=False,
        auto_views=False,
    )
