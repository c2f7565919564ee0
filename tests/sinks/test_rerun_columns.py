"""The replay logger: two synthetic flights to a real .rrd, read back with rerun-sdk's reader.

Everything asserted is known before logging: the flights' chosen truth (airspeed, wind), the
frames core's matrices (and scipy's Euler oracle), the rows of the NaN stretches.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mavframes import frames
from mavframes.sinks.rerun_columns import log_columns
from mavframes.sinks.rerun_open import open_recording
from mavframes.sinks.rerun_scene import PLOT_SPECS, SceneStyle, paths

from support.ports import free_tcp_port

STYLE = SceneStyle(triangle_m_per_mps=1.5)


@pytest.fixture(scope="module")
def replay(tmp_path_factory, flight1, flight2, read_rrd):
    path = tmp_path_factory.mktemp("replay") / "flight.rrd"
    opened = open_recording("mavframes-test", rrd_path=path)
    n = log_columns(opened.rec, [flight1[0], flight2[0]], chunk_rows=250, style=STYLE)
    opened.close()
    return n, read_rrd(path)


def matrices(col) -> np.ndarray:
    """Active matrices of a quaternion column (Rerun xyzw = scipy's scalar-last order)."""
    return Rotation.from_quat(col.values()).as_matrix()


def test_every_row_logged_and_the_file_is_complete(replay, flight1, flight2):
    n, rec = replay
    assert n == len(flight1[0]) + len(flight2[0])
    assert len(rec.recordings) == 1  # one recording; reading its footer worked


def test_every_entity_of_the_scene_exists_for_both_vehicles(replay):
    _, rec = replay
    for key in ("sys1_comp1", "sys2_comp1"):
        p = paths(key)
        expected = {
            *p.frame_paths.values(),
            *p.axes.values(),
            p.aircraft,
            p.trail,
            p.triangle,
            p.events,
        }
        expected |= {p.plots[s.key] for s in PLOT_SPECS if not s.by_wind_source}
        assert expected <= rec.entities, expected - rec.entities
    assert "/world" in rec.static
    # FRD: x forward = north, y right = east, z down
    assert rec.static["/world"]["ViewCoordinates:xyz"] == [[5, 3, 2]]
    assert {e.split("/")[2] for e in rec.entities if e.startswith("/world/")} == {
        "sys1_comp1",
        "sys2_comp1",
    }


def test_both_timelines(replay, flight1, ns_of):
    _, rec = replay
    assert rec.timelines == {"boot_time", "log_time"}
    d, truth = flight1
    body = rec.column(paths(d.vehicle).frame_paths["body"], "Transform3D:quaternion")
    np.testing.assert_array_equal(body.log_time_ns, ns_of(d.aligned.t_unix_s))
    boot = body.boot_time_ns
    assert (boot[truth.no_boot_rows] == -1).all()  # unknown boot clock: log_time only
    mask = np.ones(len(d), bool)
    mask[truth.no_boot_rows] = False
    np.testing.assert_allclose(boot[mask] / 1e9, d.aligned.t_boot_s[mask], atol=1e-6)


@pytest.mark.parametrize("flight", ["flight1", "flight2"])
def test_body_rotation_rows_and_values(replay, flight, request):
    _, rec = replay
    d, _ = request.getfixturevalue(flight)
    p = paths(d.vehicle)
    cols = {f: rec.column(p.frame_paths[f], "Transform3D:quaternion") for f in ("v1", "v2", "body")}
    assert all(len(c) == len(d) for c in cols.values())  # one row per attitude sample
    R_world_from_body = matrices(cols["v1"]) @ matrices(cols["v2"]) @ matrices(cols["body"])
    a = d.aligned
    np.testing.assert_allclose(R_world_from_body, np.swapaxes(d.R_body_from_ned, 1, 2), atol=2e-6)
    oracle = Rotation.from_euler("ZYX", np.stack([a.yaw, a.pitch, a.roll], axis=1)).as_matrix()
    np.testing.assert_allclose(R_world_from_body, oracle, atol=2e-6)


def test_a_point_on_the_body_x_axis_lands_where_the_book_says(replay, flight1):
    _, rec = replay
    d, _ = flight1
    p = paths(d.vehicle)
    position = rec.column(p.frame_paths["vehicle"], "Transform3D:translation").values()
    chain = [
        matrices(rec.column(p.frame_paths[f], "Transform3D:quaternion"))
        for f in ("v1", "v2", "body")
    ]
    for i in (0, 123, 456, 599):
        world = position[i] + chain[0][i] @ chain[1][i] @ chain[2][i] @ np.array([1.0, 0.0, 0.0])
        expected = d.aligned.position_ned[i] + d.R_body_from_ned[i].T @ np.array([1.0, 0.0, 0.0])
        np.testing.assert_allclose(world, expected, atol=1e-4)  # float32 positions


def test_wind_frame_x_axis_is_the_air_velocity(replay, flight1):
    _, rec = replay
    d, _ = flight1
    p = paths(d.vehicle)
    chain = [
        matrices(rec.column(p.frame_paths[f], "Transform3D:quaternion"))
        for f in ("v1", "v2", "body")
    ]
    stab = rec.column(p.frame_paths["stability"], "Transform3D:quaternion")
    wind = rec.column(p.frame_paths["wind"], "Transform3D:quaternion")
    defined = np.isfinite(d.alpha) & np.isfinite(d.beta)
    assert len(stab) == len(wind) == defined.sum()
    rows = np.flatnonzero(defined)
    R = chain[0][rows] @ chain[1][rows] @ chain[2][rows] @ matrices(stab) @ matrices(wind)
    i_w = R[:, :, 0]
    v_air = d.v_air_ned[rows]
    np.testing.assert_allclose(i_w, v_air / np.linalg.norm(v_air, axis=1, keepdims=True), atol=2e-6)


def test_air_frame_triads_hide_where_alpha_beta_are_undefined(replay, flight1, ns_of):
    _, rec = replay
    d, truth = flight1
    p = paths(d.vehicle)
    col = rec.column(p.axes["stability"], "TransformAxes3D:axis_length")
    t = d.aligned.t_unix_s
    shown_at = {int(ns): c[0] > 0 for ns, c in zip(col.log_time_ns, col.cells, strict=True)}
    # hidden from the start, shown at 5 m/s, hidden without wind, shown again
    expected = {
        0: False,
        truth.low_speed_rows.stop: True,
        truth.no_wind_rows.start: False,
        truth.no_wind_rows.stop: True,
    }
    assert shown_at == {int(ns_of(t[i])): v for i, v in expected.items()}
    labels = rec.column(p.axes["stability"], "Points3D:labels")
    assert [c for c in labels.cells] == [[], ["stability"], [], ["stability"]]


def test_plots_hold_the_derived_values_in_degrees(replay, flight1, flight2):
    _, rec = replay
    d, truth = flight1
    p = paths(d.vehicle)
    ab = np.array(rec.column(p.plots["alpha_beta"], "Scalars:scalars").cells, dtype=float)
    assert ab.shape == (len(d), 4)
    np.testing.assert_allclose(ab[:, 0], np.rad2deg(d.alpha), equal_nan=True)
    np.testing.assert_allclose(ab[:, 2], np.rad2deg(d.aligned.aoa_autopilot), equal_nan=True)
    assert np.isnan(ab[truth.low_speed_rows, :2]).all()
    assert np.isnan(ab[truth.no_wind_rows, :2]).all()
    assert np.isfinite(ab[100:300]).all()
    # the flight's chosen truth at 12 s: wings level, climbing at gamma_a = 5 deg with the nose
    # 4 deg above that, the air velocity 2 deg right of the nose (horizontally). Worked by hand:
    # in v1 axes V_a ~ (cos g cos s, cos g sin s, -sin g); pitching by theta gives u_r, w_r.
    g, th, sl = np.deg2rad(5.0), np.deg2rad(9.0), np.deg2rad(2.0)
    u_r = np.cos(th) * np.cos(g) * np.cos(sl) + np.sin(th) * np.sin(g)
    w_r = np.sin(th) * np.cos(g) * np.cos(sl) - np.cos(th) * np.sin(g)
    np.testing.assert_allclose(ab[120, 0], np.rad2deg(np.arctan2(w_r, u_r)), atol=1e-9)
    np.testing.assert_allclose(ab[120, 1], np.rad2deg(np.arcsin(np.cos(g) * np.sin(sl))), atol=1e-9)

    va = np.array(rec.column(p.plots["airspeed"], "Scalars:scalars").cells, dtype=float)
    defined = np.isfinite(va[:, 0])
    assert (~defined).sum() == truth.no_wind_rows.stop - truth.no_wind_rows.start
    np.testing.assert_allclose(va[defined, 0], truth.airspeed[defined], rtol=1e-9)

    fp = np.array(rec.column(p.plots["flight_path"], "Scalars:scalars").cells, dtype=float)
    np.testing.assert_allclose(fp[120, 1], 5.0, atol=1e-9)  # gamma_a = the chosen climb
    # theta - alpha: 9 deg of pitch less the alpha above (not quite gamma_a: beta is not 0)
    np.testing.assert_allclose(fp[120, 2], 9.0 - np.rad2deg(np.arctan2(w_r, u_r)), atol=1e-9)

    d2, truth2 = flight2  # no AOA_SSA: its series is all NaN (a gap, nothing made up)
    ab2 = np.array(
        rec.column(paths(d2.vehicle).plots["alpha_beta"], "Scalars:scalars").cells, dtype=float
    )
    assert np.isnan(ab2[:, 2:]).all() and np.isfinite(ab2[truth2.low_speed_rows.stop :, :2]).all()


def test_wind_series_per_source(replay, flight1, flight2):
    _, rec = replay
    d, truth = flight1
    p = paths(d.vehicle)
    wind_plot = p.source_plots["wind_speed"]
    speed = rec.column(wind_plot[0], "Scalars:scalars")  # WIND
    values = np.array([c[0] for c in speed.cells])
    assert len(values) == len(d) - (truth.no_wind_rows.stop - truth.no_wind_rows.start) + 1
    assert np.isnan(values).sum() == 1  # the line ends where the source stops
    np.testing.assert_allclose(values[np.isfinite(values)], truth.wind_speed_mps)
    direction = np.array(
        [c[0] for c in rec.column(p.source_plots["wind_from"][0], "Scalars:scalars").cells]
    )
    np.testing.assert_allclose(direction[np.isfinite(direction)], truth.wind_from_deg)
    assert len(rec.column(wind_plot[1], "Scalars:scalars")) == 0  # WIND_COV never used
    names = rec.static[wind_plot[0]]["SeriesLines:names"]
    assert names == ["sys1_comp1 wind speed (WIND)"]

    d2, truth2 = flight2
    cov = rec.column(paths(d2.vehicle).source_plots["wind_speed"][1], "Scalars:scalars")
    assert len(cov) == len(d2)
    np.testing.assert_allclose([c[0] for c in cov.cells], truth2.wind_speed_mps)


def test_wind_triangle_arrows_and_labels(replay, flight1):
    _, rec = replay
    d, truth = flight1
    p = paths(d.vehicle)
    vectors = rec.column(p.triangle, "Arrows3D:vectors").cells
    labels = rec.column(p.triangle, "Points3D:labels").cells
    assert len(vectors) == len(labels) == len(d)
    i = 250
    va, vw, vg = (np.array(v) / STYLE.triangle_m_per_mps for v in vectors[i])
    np.testing.assert_allclose(va + vw, vg, atol=1e-5)
    np.testing.assert_allclose(vw, frames.wind_ned_from_meteo(6.0, 270.0), atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(va), truth.airspeed[i], rtol=1e-6)
    assert labels[i] == [
        f"V_a {truth.airspeed[i]:.1f} m/s",
        "V_w 6.0 m/s",
        f"V_g {np.linalg.norm(d.aligned.v_ground_ned[i]):.1f} m/s",
    ]
    origins = rec.column(p.triangle, "Arrows3D:origins").cells[i]
    np.testing.assert_allclose(origins[1], vectors[i][0], atol=1e-5)  # V_w starts at V_a's tip
    # no wind: only V_g, in its own colour
    assert len(vectors[truth.no_wind_rows.start]) == 1
    assert labels[truth.no_wind_rows.start][0].startswith("V_g ")


def test_trail_segments_follow_the_position(replay, flight1):
    _, rec = replay
    d, _ = flight1
    strips = rec.column(paths(d.vehicle).trail, "LineStrips3D:strips").cells
    assert len(strips) == len(d) and strips[0] == []  # nothing before the first row
    pos = d.aligned.position_ned
    for i in (1, 300, 599):
        np.testing.assert_allclose(strips[i][0], [pos[i - 1], pos[i]], atol=1e-3)


def test_events_state_the_reasons(replay, flight1):
    _, rec = replay
    d, _ = flight1
    texts = [c[0] for c in rec.column(paths(d.vehicle).events, "TextLog:text").cells]
    assert len(texts) == 4
    assert "LOW_AIRSPEED" in texts[0] and "wind source WIND;" in texts[0]
    assert texts[1].endswith("undefined: none")
    assert "wind source none" in texts[2] and "NO_WIND" in texts[2]


def test_static_styling_logged_once(replay):
    _, rec = replay
    p1, p2 = paths("sys1_comp1"), paths("sys2_comp1")
    mesh = rec.static[p1.aircraft]
    assert len(mesh["Mesh3D:vertex_positions"]) > 30
    names1 = rec.static[p1.plots["airspeed"]]["SeriesLines:names"]
    names2 = rec.static[p2.plots["airspeed"]]["SeriesLines:names"]
    assert names1 == ["sys1_comp1 V_a", "sys1_comp1 V_a VFR_HUD", "sys1_comp1 TAS from VFR_HUD"]
    assert names2[0] == "sys2_comp1 V_a"
    colors1 = rec.static[p1.plots["airspeed"]]["SeriesLines:colors"]
    colors2 = rec.static[p2.plots["airspeed"]]["SeriesLines:colors"]
    assert colors1 != colors2  # each vehicle's series told apart
    assert rec.static[p1.axes["body"]]["Points3D:labels"] == ["body"]
    assert rec.static[p1.axes["body"]]["TransformAxes3D:axis_length"] == [
        pytest.approx(1.15 * STYLE.axis_length_m)
    ]


def test_blueprint_travels_in_the_recording(replay):
    _, rec = replay
    views = rec.views()
    by_class: dict[str, list] = {}
    for v in views:
        by_class.setdefault(v["class"], []).append(v)
    scene = [v for v in by_class["3D"] if v["origin"] == "/world"]
    assert scene and scene[0]["contents"] == ["/world/**"]
    plots = {v["origin"] for v in by_class["TimeSeries"]}
    assert {f"/plots/{s.key}" for s in PLOT_SPECS if s.view is None} <= plots
    store = scene[0]["store"]
    view = scene[0]["entity"]
    for key in ("sys1_comp1", "sys2_comp1"):  # each trail shows its history up to the cursor
        override = store[f"{view}/ViewContents/overrides/world/{key}/trail/visualizers"]
        assert "VisibleTimeRanges:ranges" in override
    eye = store[f"{view}/EyeControls3D"]
    assert eye["EyeControls3D:tracking_entity"] == [paths("sys1_comp1").aircraft]
    assert eye["EyeControls3D:eye_up"] == [[0.0, 0.0, -1.0]]


def test_bad_chunk_size_is_refused(flight1):
    import rerun as rr

    with pytest.raises(ValueError, match="chunk_rows"):
        log_columns(rr.RecordingStream("mavframes-test"), [flight1[0]], chunk_rows=0)


def test_a_sink_that_does_not_drain_is_waited_for_once(monkeypatch, flight1):
    # A viewer address where nothing listens: the first wait between chunks times out, the
    # later ones are skipped (left to the final flush), and every chunk is still sent.
    import rerun as rr

    from mavframes.sinks import rerun_columns

    port = free_tcp_port()
    rec = rr.RecordingStream("mavframes-test-stalled")
    rec.set_sinks(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
    monkeypatch.setattr(rerun_columns, "FLUSH_WAIT_S", 0.2)
    waits: list[bool] = []
    real_wait = rerun_columns._Backlog.wait

    def counted(self):
        waits.append(self.stalled)
        real_wait(self)

    monkeypatch.setattr(rerun_columns._Backlog, "wait", counted)
    table = flight1[0]
    n = log_columns(rec, [table], chunk_rows=len(table) // 4 + 1, style=STYLE)
    assert n == len(table)
    assert waits == [False, True, True]  # 4 chunks: 3 waits, the first one timed out
    rec.disconnect()
