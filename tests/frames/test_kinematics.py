"""The transport theorem against finite differences."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mavframes import frames as fr


def test_transport_theorem_against_finite_differences():
    rng = np.random.default_rng(3)
    omega_body = np.array([0.4, -0.2, 0.7])  # constant body rates [rad/s]
    A0 = Rotation.from_euler("ZYX", [0.3, 0.2, -0.1])  # R_ned_from_body at t = 0
    p0, v_ned = rng.normal(size=3), np.array([3.0, -1.0, 0.5])  # a point moving in NED

    def p_body(t: float) -> np.ndarray:
        # Body-fixed rates compose on the right: R_ned_from_body(t) = A0 * exp(omega t).
        R_ned_from_body = (A0 * Rotation.from_rotvec(omega_body * t)).as_matrix()
        return R_ned_from_body.T @ (p0 + v_ned * t)

    t, h = 1.3, 1e-6
    dp_dt_body = (p_body(t + h) - p_body(t - h)) / (2 * h)  # what an observer on the body sees
    R_ned_from_body = (A0 * Rotation.from_rotvec(omega_body * t)).as_matrix()
    inertial = fr.inertial_derivative(dp_dt_body, omega_body, p_body(t))
    # d/dt_i p is the NED velocity of the point, re-expressed in body axes.
    np.testing.assert_allclose(inertial, R_ned_from_body.T @ v_ned, atol=1e-7)
    # Without the omega x p term the answer is wrong by exactly that term.
    assert np.linalg.norm(dp_dt_body - R_ned_from_body.T @ v_ned) > 0.1
