"""Air data (V_a, alpha, beta, chi, chi_c, gamma, gamma_a) held to the chapter's identities."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mavframes import frames as fr

ang = st.floats(-np.pi, np.pi, allow_nan=False)
pitch = st.floats(-1.4, 1.4, allow_nan=False)
alpha_s = st.floats(-0.5, 0.5, allow_nan=False)
beta_s = st.floats(-0.5, 0.5, allow_nan=False)
va_s = st.floats(6.0, 60.0, allow_nan=False)
wind_c = st.floats(-15.0, 15.0, allow_nan=False)


@settings(max_examples=300)
@given(alpha_s, beta_s, va_s)
def test_air_velocity_in_body_from_the_wind_frame(alpha, beta, va):
    v_air_body = fr.rot_body_from_wind(alpha, beta) @ np.array([va, 0.0, 0.0])
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    np.testing.assert_allclose(v_air_body, va * np.array([ca * cb, sb, sa * cb]), atol=1e-12)
    # And the wind frame is the stability frame turned by beta: R_b^w = R_s^w R_b^s.
    R_bw = fr.rot_wind_from_stab(beta) @ fr.transpose(fr.rot_body_from_stab(alpha))
    np.testing.assert_allclose(fr.rot_wind_from_body(alpha, beta), R_bw, atol=1e-14)


@settings(max_examples=300)
@given(ang, pitch, ang, alpha_s, beta_s, va_s, wind_c, wind_c, st.floats(-3, 3))
def test_air_data_recovers_the_angles_it_was_built_from(
    phi, theta, psi, alpha, beta, va, wn, we, wd
):
    R = fr.rot_body_from_ned(phi, theta, psi)
    v_air_body = fr.rot_body_from_wind(alpha, beta) @ np.array([va, 0.0, 0.0])
    wind_ned = np.array([wn, we, wd])
    v_ground_ned = fr.transpose(R) @ v_air_body + wind_ned
    ad = fr.air_data(R, v_ground_ned, wind_ned)
    assert ad.airspeed == pytest.approx(va, abs=1e-9)
    assert ad.alpha == pytest.approx(alpha, abs=1e-9)
    assert ad.beta == pytest.approx(beta, abs=1e-9)
    np.testing.assert_allclose(ad.v_air_body, v_air_body, atol=1e-9)
    np.testing.assert_allclose(ad.v_ground_body, R @ v_ground_ned, atol=1e-9)
    np.testing.assert_allclose(ad.wind_body, R @ wind_ned, atol=1e-9)
    # Both forms of beta agree.
    assert fr.sideslip(ad.v_air_body) == pytest.approx(fr.sideslip_atan2(ad.v_air_body), abs=1e-12)


@settings(max_examples=200)
@given(ang, pitch, ang, alpha_s, va_s)
def test_zero_wind_and_no_sideslip(phi, theta, psi, alpha, va):
    R = fr.rot_body_from_ned(phi, theta, psi)
    v_ground_ned = fr.transpose(R) @ (fr.rot_body_from_wind(alpha, 0.0) @ [va, 0, 0])
    ad = fr.air_data(R, v_ground_ned, np.zeros(3))
    assert ad.airspeed == pytest.approx(fr.speed(v_ground_ned), abs=1e-9)
    np.testing.assert_allclose(ad.v_air_body, ad.v_ground_body, atol=1e-12)
    assert ad.beta == pytest.approx(0.0, abs=1e-9)
    assert ad.air_flight_path == pytest.approx(fr.flight_path_angle(v_ground_ned), abs=1e-9)


@settings(max_examples=200)
@given(pitch, ang, alpha_s, va_s, wind_c, wind_c)
def test_wings_level_no_sideslip_heading_is_course_and_gamma_a_is_theta_minus_alpha(
    theta, psi, alpha, va, wn, we
):
    assume(abs(theta - alpha) < np.pi / 2 - 1e-3)  # a flight-path angle lies in [-90, 90] deg
    R = fr.rot_body_from_ned(0.0, theta, psi)
    v_air_ned = fr.transpose(R) @ (fr.rot_body_from_wind(alpha, 0.0) @ [va, 0, 0])
    ad = fr.air_data(R, v_air_ned + [wn, we, 0.0], np.array([wn, we, 0.0]))
    assert fr.wrap_pi(ad.air_flight_path - (theta - alpha)) == pytest.approx(0.0, abs=1e-9)
    if va * np.cos(theta - alpha) > 1.0:  # the course of the air velocity is the heading
        chi = fr.course(v_air_ned)
        assert fr.crab_angle(chi, psi) == pytest.approx(0.0, abs=1e-9)


def test_banked_zero_wind_crab_is_not_zero_when_alpha_is():
    """psi = chi in zero wind with beta = 0 holds wings level, not in a banked turn.

    With bank phi, pitch 0 and angle of attack alpha the air velocity V_a (ca, 0, sa) has the
    belly's horizontal component sa * sphi pointing out of the turn, so
    chi - psi = -atan(tan(alpha) sin(phi)). Worked: tan 5 deg = 0.087489, times sin 30 deg =
    0.043744, atan -> 2.5048 deg.
    """
    alpha, phi = np.deg2rad(5.0), np.deg2rad(30.0)
    R = fr.rot_body_from_ned(phi, 0.0, 0.0)
    v_ground_ned = fr.transpose(R) @ (fr.rot_body_from_wind(alpha, 0.0) @ [20.0, 0, 0])
    crab = fr.crab_angle(fr.course(v_ground_ned), 0.0)
    assert np.rad2deg(crab) == pytest.approx(-np.rad2deg(np.arctan(np.tan(alpha) * np.sin(phi))))
    assert np.rad2deg(crab) == pytest.approx(-2.5048, abs=1e-4)


def test_hand_worked_crosswind():
    """Wind from 270 deg at 10 m/s blows toward the east; V_a = 20 m/s, level, alpha = beta = 0."""
    wind_ned = fr.wind_ned_from_meteo(10.0, 270.0)
    np.testing.assert_allclose(wind_ned, [0.0, 10.0, 0.0], atol=1e-12)

    # Nose north: the aircraft drifts right, course atan(10/20) = 26.57 deg, V_g = sqrt(500).
    v_ground = np.array([20.0, 0.0, 0.0]) + wind_ned
    chi = fr.course(v_ground)
    assert np.rad2deg(chi) == pytest.approx(26.5650512, abs=1e-6)
    assert fr.speed(v_ground) == pytest.approx(np.sqrt(500.0))
    assert np.rad2deg(fr.crab_angle(chi, 0.0)) == pytest.approx(26.5650512, abs=1e-6)

    # To fly a north course it crabs left into the wind: psi = -asin(10/20) = -30 deg,
    # V_g = 20 cos 30 = 17.32 m/s, crab chi - psi = +30 deg.
    psi = np.deg2rad(-30.0)
    R = fr.rot_body_from_ned(0.0, 0.0, psi)
    v_ground = np.array([20.0 * np.cos(psi), 20.0 * np.sin(psi), 0.0]) + wind_ned
    np.testing.assert_allclose(v_ground, [np.sqrt(300.0), 0.0, 0.0], atol=1e-12)
    assert fr.course(v_ground) == pytest.approx(0.0, abs=1e-12)
    assert np.rad2deg(fr.crab_angle(fr.course(v_ground), psi)) == pytest.approx(30.0)
    ad = fr.air_data(R, v_ground, wind_ned)
    assert ad.airspeed == pytest.approx(20.0)
    assert ad.alpha == pytest.approx(0.0, abs=1e-12) and ad.beta == pytest.approx(0.0, abs=1e-12)
    # In body axes the wind comes from the left: it pushes toward the right wing (+y).
    assert ad.wind_body[1] == pytest.approx(10.0 * np.cos(psi))


def test_hand_worked_climb_and_angle_of_attack():
    # Level nose, climbing at 3 m/s through still air at 20 m/s forward: the air comes from
    # above the nose, alpha = atan2(w_r, u_r) = atan2(-3, 20) < 0; gamma = asin(3/|V|).
    R = fr.rot_body_from_ned(0.0, 0.0, 0.0)
    v_ground = np.array([20.0, 0.0, -3.0])
    ad = fr.air_data(R, v_ground, np.zeros(3))
    assert np.rad2deg(ad.alpha) == pytest.approx(np.rad2deg(np.arctan2(-3.0, 20.0)))
    assert fr.flight_path_angle(v_ground) == pytest.approx(np.arcsin(3.0 / np.hypot(20.0, 3.0)))
    # Wind from the east, on the right of a nose-north aircraft, blows toward the west (-y body):
    # the air-relative velocity gains a component out the right wing, so beta > 0.
    ad2 = fr.air_data(R, np.array([20.0, 0.0, 0.0]), fr.wind_ned_from_meteo(5.0, 90.0))
    assert ad2.v_air_body[1] == pytest.approx(5.0)
    assert np.rad2deg(ad2.beta) == pytest.approx(np.rad2deg(np.arcsin(5.0 / np.hypot(20.0, 5.0))))


def test_undefined_cases_are_nan_without_warnings(recwarn):
    R = fr.rot_body_from_ned(np.zeros(4), 0.0, 0.0)
    v_ground = np.array([[20.0, 0, 0], [2.0, 0, 0], [np.nan, 0, 0], [0.3, 0.2, 0.0]])
    ad = fr.air_data(R, v_ground, np.zeros((4, 3)))
    assert np.isfinite(ad.alpha[0]) and np.isfinite(ad.beta[0])
    assert np.isnan(ad.alpha[1:]).all() and np.isnan(ad.beta[1:]).all()  # below 5 m/s, or NaN
    assert np.isnan(ad.air_flight_path[1:]).all()
    assert ad.airspeed[1] == pytest.approx(2.0)  # V_a itself is still reported
    chi = fr.course(v_ground)
    assert np.isfinite(chi[:2]).all() and np.isnan(chi[2:]).all()
    # The threshold is a parameter.
    assert np.isfinite(fr.air_data(R[1], v_ground[1], np.zeros(3), min_airspeed=1.0).alpha)
    assert np.isfinite(fr.course(v_ground[3], min_groundspeed=0.1))
    assert len(recwarn) == 0, [str(w.message) for w in recwarn]


def test_angles_wrap_to_their_documented_ranges():
    assert fr.crab_angle(np.deg2rad(10.0), np.deg2rad(350.0)) == pytest.approx(np.deg2rad(20.0))
    assert fr.crab_angle(np.pi, 0.0) == pytest.approx(np.pi)  # (-pi, pi]: +180, never -180
    assert fr.crab_angle(0.0, np.pi) == pytest.approx(np.pi)
    np.testing.assert_allclose(
        fr.wrap_360_deg([-90.0, 360.0, -1e-15, 725.0]), [270.0, 0.0, 0.0, 5.0]
    )
    np.testing.assert_allclose(fr.wrap_180_deg([180.0, -180.0, 190.0]), [180.0, 180.0, -170.0])
    assert fr.wrap_2pi(-1e-18) == 0.0
    assert np.isnan(fr.wrap_pi(np.nan))


@pytest.mark.parametrize("n", [1, 5, 1000])
def test_batches_equal_the_scalar_version(n):
    rng = np.random.default_rng(n)
    R = fr.rot_body_from_ned(*rng.uniform(-1, 1, (3, n)))
    vg = rng.normal(0, 15, (n, 3))
    w = rng.normal(0, 5, (n, 3))
    ad = fr.air_data(R, vg, w)
    for i in range(0, n, max(1, n // 7)):
        one = fr.air_data(R[i], vg[i], w[i])
        for name in ("airspeed", "alpha", "beta", "air_flight_path"):
            np.testing.assert_equal(getattr(ad, name)[i], getattr(one, name))
        np.testing.assert_allclose(ad.v_air_body[i], one.v_air_body)
