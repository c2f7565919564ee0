"""The scene's conventions, held to independent truth (scipy, hand-worked values, the flights).

No recording is written here: these are the pieces both loggers share (paths, quaternions,
the aircraft, the row values).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mavframes import frames
from mavframes.sinks.rerun_aircraft import (
    FIN_RGB,
    LEFT_WING_RGB,
    RIGHT_WING_RGB,
    aircraft_geometry,
)
from mavframes.sinks.rerun_rows import (
    ROTATING,
    RowCarry,
    arrow_labels,
    chain_quats_xyzw,
    euler_for_drawing,
    scene_rows,
)
from mavframes.sinks.rerun_scene import (
    FRAMES,
    PLOT_SPECS,
    SceneStyle,
    chase_camera,
    label_position,
    paths,
    vehicle_rgb,
)
from mavframes.tables import take_rows


def parent_from_child(q_xyzw: np.ndarray) -> np.ndarray:
    """Active matrix of a Rerun quaternion, with scipy (scalar-last, like Rerun)."""
    return Rotation.from_quat(np.asarray(q_xyzw, dtype=np.float64)).as_matrix()


def test_entity_paths_mirror_the_frame_chain():
    p = paths("sys1_comp1")
    assert p.frame_paths["vehicle"] == "/world/sys1_comp1/vehicle"
    assert p.frame_paths["v1"] == "/world/sys1_comp1/vehicle/v1"
    assert p.frame_paths["v2"] == "/world/sys1_comp1/vehicle/v1/v2"
    assert p.frame_paths["body"] == "/world/sys1_comp1/vehicle/v1/v2/body"
    assert p.frame_paths["stability"] == "/world/sys1_comp1/vehicle/v1/v2/body/stability"
    assert p.frame_paths["wind"] == "/world/sys1_comp1/vehicle/v1/v2/body/stability/wind"
    assert p.aircraft.startswith(p.frame_paths["body"] + "/")
    # every triad is its own leaf entity: hiding one hides no other frame
    assert all(p.axes[f] == p.frame_paths[f] + "/axes" for f in p.frame_paths)
    assert set(p.plots) == {s.key for s in PLOT_SPECS}
    assert p.events == "/events/sys1_comp1"


def quat_xyzw_parent_from_child(R_child_from_parent):
    """Rerun's (x, y, z, w) of a child entity from a passive matrix: the scalar-first
    quaternion the frames core gives for it (that of its transpose), reordered as the sink does."""
    return frames.quat_from_rot_body_from_ned(R_child_from_parent)[..., [1, 2, 3, 0]]


def test_quaternion_of_a_passive_matrix_is_its_transpose_in_xyzw():
    rng = np.random.default_rng(1)
    angles = rng.uniform(-3.0, 3.0, size=(50, 3))
    R_body_from_ned = frames.rot_body_from_ned(angles[:, 0], angles[:, 1], angles[:, 2])
    q = quat_xyzw_parent_from_child(R_body_from_ned)
    assert q.shape == (50, 4)
    np.testing.assert_allclose(parent_from_child(q), np.swapaxes(R_body_from_ned, 1, 2), atol=1e-6)
    # scipy's own ZYX Euler oracle: the body axes in NED
    oracle = Rotation.from_euler("ZYX", angles[:, ::-1]).as_matrix()
    np.testing.assert_allclose(parent_from_child(q), oracle, atol=1e-6)


def test_hand_worked_quaternions():
    # v1 from vehicle at psi = 90 deg: the v1 x axis (heading) points east.
    q = chain_quats_xyzw(*(np.array([v]) for v in (0.0, 0.0, np.pi / 2, 0.0, 0.0)))
    np.testing.assert_allclose(q[0, 0], [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)], atol=1e-7)
    np.testing.assert_allclose(parent_from_child(q[0, 0]) @ [1, 0, 0], [0, 1, 0], atol=1e-6)
    # nose-up pitch of 30 deg: the body nose rises, i.e. goes to -z (down is +z).
    q = chain_quats_xyzw(*(np.array([v]) for v in (0.0, np.pi / 6, 0.0, 0.0, 0.0)))
    np.testing.assert_allclose(
        parent_from_child(q[1, 0]) @ [1, 0, 0], [np.cos(np.pi / 6), 0, -0.5], atol=1e-6
    )
    # right roll of 90 deg: the right wing points down.
    q = chain_quats_xyzw(*(np.array([v]) for v in (np.pi / 2, 0.0, 0.0, 0.0, 0.0)))
    np.testing.assert_allclose(parent_from_child(q[2, 0]) @ [0, 1, 0], [0, 0, 1], atol=1e-6)


def test_chain_quaternions_are_canonical_elementary_rotations():
    # Angles past +-180 deg and NaN: each frame's quaternion is scipy's rotation about its one
    # axis with w >= 0 (the sign quat_from_euler gives), and NaN where its angle is NaN.
    rng = np.random.default_rng(5)
    angles = rng.uniform(-7.0, 7.0, (5, 200))
    angles[:, ::17] = np.nan
    phi, theta, psi, alpha, beta = angles
    q = chain_quats_xyzw(phi, theta, psi, alpha, beta)
    assert q.shape == (5, 200, 4) and q.dtype == np.float32
    for k, (axis, a) in enumerate(
        (("z", psi), ("y", theta), ("x", phi), ("y", -alpha), ("z", beta))
    ):
        bad = np.isnan(a)
        assert np.isnan(q[k, bad]).all()
        want = Rotation.from_euler(axis, a[~bad, None]).as_quat()  # x, y, z, w
        want = np.where(want[:, 3:] < 0, -want, want)
        np.testing.assert_allclose(q[k, ~bad], want, atol=1e-7)
        assert (q[k, ~bad, 3] >= 0).all()


def test_stability_and_wind_transforms_follow_the_book():
    rng = np.random.default_rng(2)
    alpha, beta = rng.uniform(-0.4, 0.4, 20), rng.uniform(-0.3, 0.3, 20)
    z = np.zeros(20)
    q = chain_quats_xyzw(z, z, z, alpha, beta)
    # p_body = R_body_from_stab p_stab; p_stab = R_wind_from_stab^T p_wind
    np.testing.assert_allclose(parent_from_child(q[3]), frames.rot_body_from_stab(alpha), atol=1e-6)
    np.testing.assert_allclose(
        parent_from_child(q[4]), np.swapaxes(frames.rot_wind_from_stab(beta), 1, 2), atol=1e-6
    )
    # the wind x axis in body axes is V_a's direction (cos a cos b, sin b, sin a cos b)
    i_w = np.einsum(
        "nij,nj->ni",
        parent_from_child(q[3]) @ parent_from_child(q[4]),
        np.tile([1.0, 0, 0], (20, 1)),
    )
    expected = np.stack(
        [np.cos(alpha) * np.cos(beta), np.sin(beta), np.sin(alpha) * np.cos(beta)], axis=1
    )
    np.testing.assert_allclose(i_w, expected, atol=1e-6)


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2])
def test_gimbal_lock_still_draws_the_true_body_frame(theta):
    R = frames.rot_body_from_ned(0.3, theta, 1.1)[None]
    phi, th, psi = euler_for_drawing(R)
    assert np.isfinite(phi).all() and np.isfinite(psi).all()
    np.testing.assert_allclose(frames.rot_body_from_ned(phi, th, psi), R, atol=1e-6)
    # the table's own angles are NaN there: the plots keep NaN
    assert np.isnan(frames.euler_from_rot_body_from_ned(R)[2]).all()


def test_aircraft_geometry_nose_wing_fin():
    pos, normals, colors = aircraft_geometry(span_m=10.0)
    assert pos.shape == normals.shape == colors.shape and pos.shape[1] == 3
    assert pos.shape[0] % 3 == 0
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    nose = pos[np.argmax(pos[:, 0])]
    assert nose[0] > 3.0 and abs(nose[1]) < 1e-6  # nose on +x, on the centre line
    assert pos[:, 0].min() < -6.0  # tail behind
    np.testing.assert_allclose([pos[:, 1].min(), pos[:, 1].max()], [-5.0, 5.0], atol=1e-5)
    right = (colors == RIGHT_WING_RGB).all(axis=1)
    left = (colors == LEFT_WING_RGB).all(axis=1)
    fin = (colors == FIN_RGB).all(axis=1)
    assert pos[right, 1].min() >= 0.0 and pos[right, 1].max() == pytest.approx(5.0)
    assert pos[left, 1].max() <= 0.0
    assert pos[fin, 2].min() < -1.0 and pos[fin, 2].max() <= 0.0  # fin up = -z
    assert abs(pos[fin, 1]).max() < 1e-6


def test_labels_spread_and_lengths_differ():
    style = SceneStyle()
    lengths = [f.length for f in FRAMES]
    assert len(set(lengths)) == len(lengths)
    tips = {f.name: label_position(f.name, style) for f in FRAMES}
    assert np.linalg.norm(tips["body"]) == pytest.approx(1.15 * style.axis_length_m)


def test_vehicle_colours_differ():
    base = (80, 200, 120)
    shades = {vehicle_rgb(base, k) for k in range(3)}
    assert len(shades) == 3 and vehicle_rgb(base, 0) == base


def test_arrow_labels_hand_worked():
    speeds = np.array([[21.34, 6.0, 25.96], [1.0, 2.0, 3.0]])
    ok = np.array([[True, True, True], [False, False, True]])
    assert arrow_labels(speeds, ok) == [
        "V_a 21.3 m/s",
        "V_w 6.0 m/s",
        "V_g 26.0 m/s",
        "V_g 3.0 m/s",
    ]


def test_scene_rows_against_the_flight_truth(flight1):
    d, truth = flight1
    style = SceneStyle(triangle_m_per_mps=2.0)
    rows = scene_rows(d, style)
    n = len(d)
    assert len(rows) == n and rows.quats.shape == (len(ROTATING), n, 4)
    # undefined stretches: alpha/beta below 5 m/s, no wind source
    assert not rows.air_ok[truth.low_speed_rows].any() and rows.air_ok[truth.low_speed_rows.stop]
    assert not rows.air_ok[truth.no_wind_rows].any()
    assert rows.air_ok[100:300].all()
    assert rows.attitude_ok.all()
    # the triangle closes: V_a + V_w = V_g, in metres at 2 m per m/s, at known speeds
    i = 200
    va, vw, vg = rows.tri_vector[i]
    np.testing.assert_allclose(va + vw, vg, atol=1e-9)
    np.testing.assert_allclose(rows.tri_origin[i, 1], va)
    np.testing.assert_allclose(np.linalg.norm(va) / 2.0, truth.airspeed[i], rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(vw) / 2.0, truth.wind_speed_mps, rtol=1e-9)
    no_wind = truth.no_wind_rows
    assert rows.tri_ok[no_wind, :2].sum() == 0 and rows.tri_ok[no_wind, 2].all()
    # the wind plot series: WIND rows, plus the first row after each WIND stretch (a gap)
    j = 0  # SERIES_SOURCES[0] == "WIND"
    logged = rows.source_logged[:, j]
    assert logged.sum() == n - (truth.no_wind_rows.stop - truth.no_wind_rows.start) + 1
    assert np.isnan(rows.source_scalars["wind_speed"][truth.no_wind_rows.start, j])
    np.testing.assert_allclose(rows.source_scalars["wind_speed"][250, j], truth.wind_speed_mps)
    np.testing.assert_allclose(rows.source_scalars["wind_from"][250, j], truth.wind_from_deg)
    # one event per change of flags or source
    assert rows.event[0] and rows.event[no_wind.start] and rows.event[no_wind.stop]
    assert not rows.event[truth.no_wind_rows.start + 1]


def test_row_by_row_equals_the_whole_table(flight1):
    d, _ = flight1
    style = SceneStyle()
    whole = scene_rows(d, style)
    starts = {0: RowCarry()}
    for start in (76, 295, 345):
        starts[start] = scene_rows(take_rows(d, slice(0, start)), style).carry()
    checked = 0
    for start, carry in starts.items():
        for i in range(start, start + 10):  # one row at a time, each with the last one's carry
            one = scene_rows(take_rows(d, slice(i, i + 1)), style, carry)
            carry = one.carry()
            checked += 1
            np.testing.assert_array_equal(one.quats[:, 0], whole.quats[:, i])
            np.testing.assert_array_equal(one.trail_segment[0], whole.trail_segment[i])
            assert one.trail_ok[0] == whole.trail_ok[i]
            assert one.air_changed[0] == whole.air_changed[i]
            assert one.event[0] == whole.event[i]
            np.testing.assert_array_equal(one.source_logged[0], whole.source_logged[i])
    assert checked == 40
    # the stretches' edges are among them: the carry really matters there
    assert whole.air_changed[[80, 300, 350]].all() and whole.event[[80, 300, 350]].all()


def test_chase_camera_behind_and_above(flight1):
    d, _ = flight1
    eye, target = chase_camera(d, SceneStyle(camera_distance_m=50.0))
    np.testing.assert_allclose(target, d.aligned.position_ned[0])
    offset = eye - target
    assert np.linalg.norm(offset) == pytest.approx(50.0)
    heading = np.array([np.cos(d.aligned.yaw[0]), np.sin(d.aligned.yaw[0]), 0.0])
    assert offset @ heading < 0  # behind
    assert offset[2] < 0  # above (NED: up is -z)
