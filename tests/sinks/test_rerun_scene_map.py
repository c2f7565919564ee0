"""The map beside the 3D scene: the track, the aircraft and the wind arrow, read back.

Truth: the synthetic flights' positions and wind (chosen before anything is logged, placed on
the map at a known origin), a hand-worked arrow, and a real log's GLOBAL_POSITION_INT read by
pymavlink message by message. (That live draws the same map as replay is held by
``test_rerun_live.py``, which compares every entity.)
"""

from __future__ import annotations

import numpy as np
import pytest

from mavframes.frames.geodetic import EARTH_RADIUS_M
from mavframes.pipeline import read_log
from mavframes.sinks.rerun_columns import log_columns
from mavframes.sinks.rerun_open import open_recording
from mavframes.sinks.rerun_rows import wind_arrow_lat_lon
from mavframes.sinks.rerun_scene import MAP_WIND_ARROW_S, paths

from support.rrd import Recording


def _metres(lat_lon_from: np.ndarray, lat_lon_to: np.ndarray) -> np.ndarray:
    """North and east [m] from one (lat, lon) [deg] to another, on the tangent plane."""
    d = np.deg2rad(np.asarray(lat_lon_to) - np.asarray(lat_lon_from))
    lat = np.deg2rad(np.asarray(lat_lon_from)[..., 0])
    return np.stack([d[..., 0] * EARTH_RADIUS_M, d[..., 1] * EARTH_RADIUS_M * np.cos(lat)], -1)


def test_wind_arrow_by_hand():
    # 8 m/s from 270 deg blows toward the east: a 240 m shaft due east, barbs back west.
    here = np.array([[47.0, 8.0]])
    arrow = wind_arrow_lat_lon(here, np.array([[0.0, 8.0, 0.0]]))[0]
    ne = _metres(here[0], arrow)
    np.testing.assert_allclose(ne[0], [0.0, 0.0], atol=1e-9)  # tail at the aircraft
    np.testing.assert_allclose(ne[1], [0.0, 8.0 * MAP_WIND_ARROW_S], atol=1e-6)
    barb = 0.25 * 8.0 * MAP_WIND_ARROW_S
    c, s = np.cos(np.deg2rad(30.0)), np.sin(np.deg2rad(30.0))
    barbs = sorted([tuple(ne[2]), tuple(ne[4])])  # back from the tip, 30 deg either side
    np.testing.assert_allclose(barbs, [[-barb * s, 240.0 - barb * c], [barb * s, 240.0 - barb * c]],
                               atol=1e-6)  # fmt: skip
    np.testing.assert_allclose(ne[3], ne[1])
    # Calm air, unknown wind or unknown position: no arrow.
    none = wind_arrow_lat_lon(
        np.array([[47.0, 8.0], [47.0, 8.0], [np.nan, np.nan]]),
        np.array([[0.01, 0.0, 0.0], [np.nan, np.nan, np.nan], [3.0, 0.0, 0.0]]),
    )
    assert np.isnan(none).all()


@pytest.fixture(scope="module")
def replay(tmp_path_factory, flight1):
    path = tmp_path_factory.mktemp("map") / "map.rrd"
    opened = open_recording("mavframes-test", rrd_path=path)
    log_columns(opened.rec, [flight1[0]])
    opened.close()
    return Recording(path)


def test_map_aircraft_and_track_follow_the_flight(replay, flight1):
    d, _ = flight1
    p = paths(d.vehicle)
    lat_lon = np.stack([d.aligned.lat_deg, d.aligned.lon_deg], axis=1)
    aircraft = replay.column(p.map_aircraft, "GeoPoints:positions")
    np.testing.assert_allclose(aircraft.values(), lat_lon, rtol=0, atol=1e-12)
    # Back to metres from the origin: the synthetic flight's own NED positions.
    ne = _metres(lat_lon[:1], aircraft.values())
    np.testing.assert_allclose(ne, d.aligned.position_ned[:, :2] - d.aligned.position_ned[0, :2],
                               atol=0.05)  # fmt: skip
    track = replay.column(p.map_track, "GeoLineStrings:line_strings")
    segments = [np.asarray(c[0]) for c in track.cells if c]
    assert len(segments) == len(d) - 1  # every row joined to the one before
    for k in (0, len(segments) // 2, len(segments) - 1):
        np.testing.assert_allclose(segments[k], lat_lon[k : k + 2], atol=1e-12)


def test_map_wind_arrow_points_downwind(replay, flight1):
    d, truth = flight1
    arrows = replay.column(paths(d.vehicle).map_wind, "GeoLineStrings:line_strings")
    rows = [np.asarray(c[0]) for c in arrows.cells if c]
    has_wind = np.isfinite(truth.wind_ned).all(axis=1)
    assert len(rows) == int(has_wind.sum())  # no arrow where the flight had no wind source
    toward_deg = (truth.wind_from_deg + 180.0) % 360.0
    for arrow in rows[:: max(len(rows) // 20, 1)]:
        n, e = _metres(arrow[0], arrow[1])
        assert np.rad2deg(np.arctan2(e, n)) % 360.0 == pytest.approx(toward_deg, abs=0.01)
        assert np.hypot(n, e) == pytest.approx(truth.wind_speed_mps * MAP_WIND_ARROW_S, rel=1e-3)


def test_map_view_sits_below_the_scene_in_the_layout(replay, flight1):
    key = flight1[0].vehicle.key
    views = {v["name"]: v for v in replay.views()}
    map_view = views["Map"]
    assert map_view["class"] == "Map"
    assert map_view["origin"] == "/map"
    store = map_view["store"]
    # The 3D scene and the map share one container, the map second (below it).
    containers = [c for e, c in store.items() if "ContainerBlueprint:contents" in c]
    scene_entity = views["Frames (NED)"]["entity"]
    pair = [c["ContainerBlueprint:contents"] for c in containers]
    assert any(
        [scene_entity.split("/")[-1], map_view["entity"].split("/")[-1]]
        == [x.split("/")[-1] for x in contents]
        for contents in pair
    ), pair
    # The track keeps its whole history up to the time cursor on both timelines.
    override = store[f"{map_view['entity']}/ViewContents/overrides/map/{key}/track/visualizers"]
    ranges = override["VisibleTimeRanges:ranges"]
    assert sorted(r["timeline"] for r in ranges) == ["boot_time", "log_time"]
    # From the start (no bound) to the cursor (0 relative to it), as the 3D trail.
    assert all(r["range"] == {"start": None, "end": 0} for r in ranges), ranges


def _pymavlink_fixes(path) -> list[tuple[float, float, float]]:
    """(t_unix_s, lat, lon) of every GLOBAL_POSITION_INT with a fix, by pymavlink's reader."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    out = []
    while (m := conn.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        if abs(m.lat) > 1e5:
            out.append((m._timestamp, m.lat * 1e-7, m.lon * 1e-7))
    conn.close()
    return out


def test_real_log_map_matches_global_position_int(shared_tlog, tmp_path):
    path = shared_tlog("ap_plane47_sitl_wind8_from270.tlog")
    flight = read_log(path)
    out = tmp_path / "p47.rrd"
    opened = open_recording("mavframes-test", rrd_path=out)
    log_columns(opened.rec, flight.vehicles)
    opened.close()
    rec = Recording(out)
    d = flight.vehicles[0]
    aircraft = rec.column(paths(d.vehicle).map_aircraft, "GeoPoints:positions")
    got = aircraft.values()
    # Nothing before the fix: ArduPilot SITL sends lat/lon a few hundred degE7 from (0, 0).
    assert (np.abs(got) > 1.0).all()
    fixes = np.array(_pymavlink_fixes(path))
    t_ns = aircraft.log_time_ns
    at = np.clip(np.searchsorted(fixes[:, 0] * 1e9, t_ns), 1, len(fixes) - 1)
    # Each drawn position lies on the way between the fixes before and after it (<= 15 m off).
    for i in range(0, len(got), 97):
        before, after = fixes[at[i] - 1, 1:], fixes[at[i], 1:]
        span = np.hypot(*_metres(before, after))
        off = min(np.hypot(*_metres(before, got[i])), np.hypot(*_metres(after, got[i])))
        assert off <= span + 15.0
    # The whole track is the airfield's: two laps of a 0.8 x 1.4 km rectangle, with the
    # take-off and landing legs (no jump to the far side of the world).
    ne = _metres(got[:1], got)
    extent = ne.max(axis=0) - ne.min(axis=0)
    assert 600.0 < extent.min() < 1100.0 and 1200.0 < extent.max() < 3000.0
