"""The chapter-2 rotation chain held to identities, to scipy as oracle, and to worked cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from mavframes import frames as fr

roll = st.floats(-np.pi, np.pi, allow_nan=False)
pitch = st.floats(-np.pi / 2, np.pi / 2, allow_nan=False)
yaw = st.floats(-np.pi, np.pi, allow_nan=False)
# Pitch strictly away from gimbal lock (cos(theta) >= 0.01) for Euler round trips.
pitch_free = st.floats(-1.56, 1.56, allow_nan=False)
unit_quat = arrays(np.float64, 4, elements=st.floats(-1, 1, allow_nan=False)).filter(
    lambda q: np.linalg.norm(q) > 0.1
)


def _is_rotation(R: np.ndarray) -> None:
    I = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), I, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


@settings(max_examples=300)
@given(roll, pitch, yaw)
def test_every_matrix_is_a_proper_rotation(phi, theta, psi):
    for R in (
        fr.rot_v1_from_ned(psi),
        fr.rot_v2_from_v1(theta),
        fr.rot_body_from_v2(phi),
        fr.rot_body_from_ned(phi, theta, psi),
        fr.rot_body_from_stab(theta),
        fr.rot_wind_from_stab(psi),
        fr.rot_wind_from_body(theta, psi),
        fr.rot_body_from_wind(theta, psi),
    ):
        _is_rotation(R)


@settings(max_examples=300)
@given(roll, pitch, yaw)
def test_closed_form_equals_product_of_the_three(phi, theta, psi):
    product = fr.rot_body_from_v2(phi) @ fr.rot_v2_from_v1(theta) @ fr.rot_v1_from_ned(psi)
    np.testing.assert_allclose(fr.rot_body_from_ned(phi, theta, psi), product, atol=1e-14)


@settings(max_examples=200)
@given(roll, pitch, yaw)
def test_matches_scipy_zyx_intrinsic(phi, theta, psi):
    # scipy's from_euler("ZYX") is the active rotation body -> NED; ours is passive NED -> body.
    R_ned_from_body = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
    np.testing.assert_allclose(fr.rot_body_from_ned(phi, theta, psi), R_ned_from_body.T, atol=1e-12)
    # scipy quaternions are (x, y, z, w), and ours are MAVLink's (w, x, y, z), both body -> NED.
    x, y, z, w = Rotation.from_euler("ZYX", [psi, theta, phi]).as_quat()
    q = np.array([w, x, y, z]) * (1 if w >= 0 else -1)
    np.testing.assert_allclose(fr.quat_from_euler(phi, theta, psi), q, atol=1e-12)


@settings(max_examples=200)
@given(roll, pitch, yaw, roll, pitch, yaw)
def test_composition_and_inverse(a1, b1, c1, a2, b2, c2):
    R_b_from_a = fr.rot_body_from_ned(a1, b1, c1)
    R_c_from_b = fr.rot_body_from_ned(a2, b2, c2)
    R_c_from_a = R_c_from_b @ R_b_from_a
    _is_rotation(R_c_from_a)
    np.testing.assert_allclose(fr.transpose(R_b_from_a) @ R_b_from_a, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.linalg.inv(R_c_from_a), fr.transpose(R_c_from_a), atol=1e-12)
    # The composed attitude survives the quaternion path everywhere ...
    q = fr.quat_from_rot_body_from_ned(R_c_from_a)
    np.testing.assert_allclose(fr.rot_body_from_ned_from_quat(q), R_c_from_a, atol=1e-12)
    # ... and the Euler path wherever the composed pitch is away from gimbal lock.
    if np.hypot(R_c_from_a[0, 0], R_c_from_a[0, 1]) > 1e-3:
        R_back = fr.rot_body_from_ned(*fr.euler_from_rot_body_from_ned(R_c_from_a))
        np.testing.assert_allclose(R_back, R_c_from_a, atol=1e-9)


@settings(max_examples=300)
@given(roll, pitch_free, yaw)
def test_euler_matrix_quaternion_round_trips(phi, theta, psi):
    R = fr.rot_body_from_ned(phi, theta, psi)
    phi2, theta2, psi2 = fr.euler_from_rot_body_from_ned(R)
    np.testing.assert_allclose(fr.wrap_pi(np.array([phi2 - phi, psi2 - psi])), 0, atol=1e-9)
    assert abs(theta2 - theta) < 1e-9
    q = fr.quat_from_rot_body_from_ned(R)
    np.testing.assert_allclose(q, fr.quat_from_euler(phi, theta, psi), atol=1e-12)
    np.testing.assert_allclose(fr.rot_body_from_ned_from_quat(q), R, atol=1e-12)
    phi3, theta3, psi3 = fr.euler_from_quat(q)
    np.testing.assert_allclose(
        fr.wrap_pi(np.array([phi3 - phi, theta3 - theta, psi3 - psi])), 0, atol=1e-8
    )


@settings(max_examples=300)
@given(unit_quat)
def test_quaternion_matrix_round_trip_any_attitude(q):
    q = q / np.linalg.norm(q)
    q = q if q[0] >= 0 else -q
    R = fr.rot_body_from_ned_from_quat(q)
    _is_rotation(R)
    q2 = fr.quat_from_rot_body_from_ned(R)
    # q and -q are the same attitude; at w == 0 the canonical sign is ambiguous.
    assert min(np.abs(q2 - q).max(), np.abs(q2 + q).max()) < 1e-12


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2])
@pytest.mark.parametrize("phi,psi", [(0.0, 0.0), (0.3, 1.2), (-2.0, -0.7), (3.0, 3.1)])
def test_gimbal_lock_quaternion_path_stays_exact(theta, phi, psi):
    R = fr.rot_body_from_ned(phi, theta, psi)
    q = fr.quat_from_euler(phi, theta, psi)
    # Quaternion <-> matrix is exact at theta = +-90 deg ...
    np.testing.assert_allclose(fr.rot_body_from_ned_from_quat(q), R, atol=1e-12)
    np.testing.assert_allclose(
        fr.rot_body_from_ned_from_quat(fr.quat_from_rot_body_from_ned(R)), R, atol=1e-12
    )
    # ... while the Euler angles are singular: pitch exact, roll and yaw NaN (no made-up split).
    phi2, theta2, psi2 = fr.euler_from_quat(q)
    assert abs(theta2 - theta) < 1e-6
    assert np.isnan(phi2) and np.isnan(psi2)
    # The body x axis points straight up or down, whatever phi and psi were.
    x_body_in_ned = fr.transpose(R) @ np.array([1.0, 0, 0])
    np.testing.assert_allclose(x_body_in_ned, [0, 0, -np.sign(theta)], atol=1e-12)


def test_hand_worked_rotations():
    # Nose east (psi = 90 deg): a vector pointing north is on the aircraft's left (-y body).
    np.testing.assert_allclose(
        fr.rot_body_from_ned(0, 0, np.pi / 2) @ [1, 0, 0], [0, -1, 0], atol=1e-15
    )
    # Pitch up 30 deg: "down" in NED is (-sin 30, 0, cos 30) in body, partly toward the tail.
    np.testing.assert_allclose(
        fr.rot_body_from_ned(0, np.deg2rad(30), 0) @ [0, 0, 1],
        [-0.5, 0, np.sqrt(3) / 2],
        atol=1e-15,
    )
    # Right bank 90 deg: the right wing points down, so "down" in NED is +y in body.
    np.testing.assert_allclose(
        fr.rot_body_from_ned(np.pi / 2, 0, 0) @ [0, 0, 1], [0, 1, 0], atol=1e-15
    )
    # MAVLink quaternion of a 90 deg yaw: a half-angle rotation about down, (cos 45, 0, 0, sin 45).
    np.testing.assert_allclose(
        fr.quat_from_euler(0, 0, np.pi / 2), [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-15
    )


@pytest.mark.parametrize("shape", [(), (1,), (7,), (2, 3)])
def test_batch_shapes_match_a_loop_over_scalars(shape):
    rng = np.random.default_rng(7)
    phi = rng.uniform(-np.pi, np.pi, shape)
    theta = rng.uniform(-1.5, 1.5, shape)
    psi = rng.uniform(-np.pi, np.pi, shape)
    R = fr.rot_body_from_ned(phi, theta, psi)
    q = fr.quat_from_euler(phi, theta, psi)
    assert R.shape == shape + (3, 3) and q.shape == shape + (4,)
    for idx in np.ndindex(shape):
        np.testing.assert_allclose(R[idx], fr.rot_body_from_ned(phi[idx], theta[idx], psi[idx]))
        np.testing.assert_allclose(q[idx], fr.quat_from_euler(phi[idx], theta[idx], psi[idx]))
    e = fr.euler_from_rot_body_from_ned(R)
    assert all(a.shape == shape for a in e)


def test_nan_propagates_without_warnings(recwarn):
    R = fr.rot_body_from_ned(0.1, np.array([0.2, np.nan]), 0.3)
    assert np.isnan(R[1]).all() and np.isfinite(R[0]).all()
    q = fr.quat_from_rot_body_from_ned(R)
    assert np.isnan(q[1]).all() and np.isfinite(q[0]).all()
    assert np.isnan(fr.rot_body_from_ned_from_quat(np.zeros(4))).all()
    e = fr.euler_from_quat(np.array([[1.0, 0, 0, 0], [np.nan, 0, 0, 0]]))
    assert [float(a[0]) for a in e] == [0.0, 0.0, 0.0] and all(np.isnan(a[1]) for a in e)
    assert len(recwarn) == 0, [str(w.message) for w in recwarn]


def test_yaw_range_is_half_open():
    # yaw = -pi and +pi are the same heading; the extracted value is always in (-pi, pi].
    _, _, psi = fr.euler_from_rot_body_from_ned(
        fr.rot_body_from_ned(0, 0, np.array([-np.pi, np.pi]))
    )
    np.testing.assert_allclose(psi, [np.pi, np.pi])
