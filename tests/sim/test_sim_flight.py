"""The simulated flight's truth, held to identities that do not go through its construction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson
from scipy.spatial.transform import Rotation

from mavframes import frames
from mavframes.sim import Flight, SimConfig
from mavframes.sim.plan import PLANS, TRANSITION_S, Profile, Segment, turn

G = 9.80665


@pytest.fixture(scope="module")
def tour() -> Flight:
    return Flight(SimConfig(duration_s=300.0, wind_speed_mps=7.0, wind_from_deg=250.0))


@pytest.fixture(scope="module")
def tour_truth(tour: Flight):
    return tour.truth(np.arange(0.0, 300.0, 0.02))


def _steady(flight: Flight, truth, name: str) -> np.ndarray:
    """Mask of the samples in the steady part of the segments called ``name``."""
    prof = flight.profile
    idx = [k for k, s in enumerate(flight.segments) if s.name == name]
    assert idx, name
    t_in = truth.t_s - truth.lap * prof.period_s - prof.starts[truth.segment]
    end = prof.durations[truth.segment]
    return np.isin(truth.segment, idx) & (t_in > TRANSITION_S + 0.1) & (t_in < end - 0.1)


def test_tour_has_every_manoeuvre_and_lasts_about_five_minutes():
    segs = PLANS["tour"](22.0)
    period = sum(s.duration_s for s in segs)
    assert 270.0 <= period <= 330.0
    names = {s.name for s in segs}
    assert {"turn_left_360", "climb", "descent", "sideslip_right", "sideslip_left"} <= names
    assert any(s.bank_deg > 0 for s in segs) and any(s.bank_deg < 0 for s in segs)
    assert segs[0].bank_deg == segs[-1].bank_deg == 0 and segs[-1].gamma_a_deg == 0


def test_air_velocity_in_body_axes_is_the_textbook_form_of_alpha_and_beta(tour_truth):
    tr = tour_truth
    ca, sa, cb, sb = np.cos(tr.alpha), np.sin(tr.alpha), np.cos(tr.beta), np.sin(tr.beta)
    expected = tr.airspeed[:, None] * np.stack([ca * cb, sb, sa * cb], axis=-1)
    np.testing.assert_allclose(tr.v_air_body, expected, atol=1e-9)
    # and the attitude re-expresses the NED air velocity as exactly that body vector
    np.testing.assert_allclose(
        frames.ned_to_body(tr.R_body_from_ned, tr.v_air_ned), expected, atol=1e-9
    )
    # the frames core, from attitude + ground velocity + wind only, recovers the angles
    ad = frames.air_data(tr.R_body_from_ned, tr.v_ground_ned, tr.wind_ned)
    np.testing.assert_allclose(ad.alpha, tr.alpha, atol=1e-10)
    np.testing.assert_allclose(ad.beta, tr.beta, atol=1e-10)
    np.testing.assert_allclose(ad.airspeed, 22.0, atol=1e-9)
    np.testing.assert_allclose(ad.air_flight_path, tr.air_flight_path, atol=1e-10)


def test_ground_velocity_is_air_velocity_plus_wind(tour_truth):
    tr = tour_truth
    np.testing.assert_allclose(tr.v_ground_ned, tr.v_air_ned + tr.wind_ned, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(tr.v_air_ned, axis=-1), tr.airspeed, atol=1e-9)
    # 7 m/s from 250 deg blows toward 70 deg: north and east components by hand
    w = tr.wind_ned[0]
    np.testing.assert_allclose(
        w, [7 * math.cos(math.radians(70)), 7 * math.sin(math.radians(70)), 0.0], atol=1e-12
    )


def test_position_is_the_integral_of_ground_velocity(tour: Flight):
    t = np.arange(0.0, 300.0 + 1e-9, 0.01)
    tr = tour.truth(t)
    integral = cumulative_simpson(tr.v_ground_ned, x=t, axis=0, initial=0.0)
    np.testing.assert_allclose(tr.position_ned - tr.position_ned[0], integral, atol=2e-3)
    assert tr.position_ned[0].tolist() == [0.0, 0.0, -100.0]
    # a few kilometres flown, so the comparison is not of small numbers
    assert np.abs(integral).max() > 1000.0


def test_euler_angles_and_quaternion_match_scipy(tour_truth):
    tr = tour_truth.take(slice(None, None, 97))
    R_ned_from_body = Rotation.from_euler("ZYX", np.stack([tr.yaw, tr.pitch, tr.roll], -1))
    np.testing.assert_allclose(
        R_ned_from_body.as_matrix(), np.swapaxes(tr.R_body_from_ned, -1, -2), atol=1e-12
    )
    q_scipy = Rotation.from_matrix(np.swapaxes(tr.R_body_from_ned, -1, -2)).as_quat()  # xyzw
    q = np.concatenate([q_scipy[:, 3:], q_scipy[:, :3]], axis=-1)
    q *= np.sign(q[:, :1])
    np.testing.assert_allclose(tr.q_wxyz, q, atol=1e-12)


def test_body_rates_are_the_attitude_derivative(tour: Flight):
    t = np.arange(0.5, 299.5, 0.37)
    h = 1e-4
    tr, ahead, behind = tour.truth(t), tour.truth(t + h), tour.truth(t - h)
    # passive attitude: dR/dt = -[omega x] R, so -(dR/dt) R^T is the skew matrix of omega
    R_dot = (ahead.R_body_from_ned - behind.R_body_from_ned) / (2 * h)
    W = -R_dot @ np.swapaxes(tr.R_body_from_ned, -1, -2)
    omega_fd = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=-1)
    np.testing.assert_allclose(tr.omega_body, omega_fd, atol=2e-6)
    assert np.abs(tr.omega_body).max() > 0.2  # the turns really rotate the body
    # transport theorem: the inertial derivative of the air velocity, in body axes
    dva_body = (ahead.v_air_body - behind.v_air_body) / (2 * h)
    dva_ned = (ahead.v_air_ned - behind.v_air_ned) / (2 * h)
    np.testing.assert_allclose(
        frames.inertial_derivative(dva_body, tr.omega_body, tr.v_air_body),
        frames.ned_to_body(tr.R_body_from_ned, dva_ned),
        atol=2e-5,
    )
    # the acceleration is the derivative of the ground velocity
    dvg = (ahead.v_ground_ned - behind.v_ground_ned) / (2 * h)
    np.testing.assert_allclose(tr.accel_ned, dvg, atol=1e-5)


def test_coordinated_turns_have_no_sideslip_and_the_rate_of_their_bank(tour, tour_truth):
    tr = tour_truth
    turning = np.zeros(len(tr), bool)
    for name in ("turn_left_360", "turn_right_180", "turn_right_90", "turn_left_270"):
        turning |= _steady(tour, tr, name)
    assert turning.sum() > 2000
    np.testing.assert_allclose(tr.beta[turning], 0.0, atol=1e-15)
    # bank of the wind frame, recovered from the attitude and alpha
    R_wind = frames.rot_wind_from_body(tr.alpha, tr.beta) @ tr.R_body_from_ned
    mu = frames.euler_from_rot_body_from_ned(R_wind)[0]
    chi_a = np.unwrap(np.arctan2(tr.v_air_ned[:, 1], tr.v_air_ned[:, 0]))
    rate = np.gradient(chi_a, tr.t_s)
    np.testing.assert_allclose(
        rate[turning], G * np.tan(mu[turning]) / tr.airspeed[turning], atol=1e-5
    )
    assert np.degrees(np.abs(mu[turning])).max() == pytest.approx(35.0, abs=1e-6)
    assert np.all(np.sign(mu[turning]) == np.sign(rate[turning]))


def test_the_full_circle_turns_by_360_degrees(tour, tour_truth):
    tr = tour_truth
    k = next(i for i, s in enumerate(tour.segments) if s.name == "turn_left_360")
    p = tour.profile
    t0, t1 = p.starts[k] - 1.0, p.starts[k] + p.durations[k] + TRANSITION_S + 1.0
    sel = (tr.t_s >= t0) & (tr.t_s <= t1)
    chi_a = np.unwrap(np.arctan2(tr.v_air_ned[sel, 1], tr.v_air_ned[sel, 0]))
    assert np.degrees(chi_a[-1] - chi_a[0]) == pytest.approx(-360.0, abs=1e-6)


def test_sideslip_segment_holds_the_configured_beta_at_constant_heading(tour, tour_truth):
    tr = tour_truth
    for name, beta_deg in (("sideslip_right", 6.0), ("sideslip_left", -6.0)):
        sel = _steady(tour, tr, name)
        assert sel.sum() > 500
        np.testing.assert_allclose(np.degrees(tr.beta[sel]), beta_deg, atol=1e-12)
        # beta from the body-axis air velocity, the textbook way
        np.testing.assert_allclose(
            np.degrees(np.arcsin(tr.v_air_body[sel, 1] / tr.airspeed[sel])), beta_deg, atol=1e-9
        )
        np.testing.assert_allclose(tr.omega_body[sel], 0.0, atol=1e-12)  # steady heading
        assert np.ptp(tr.yaw[sel]) < 1e-12
        # cross-controlled: the wings bank toward the slip
        assert np.all(np.sign(tr.roll[sel]) == np.sign(beta_deg))


def test_zero_wind_gives_the_textbook_identities():
    f = Flight(SimConfig(duration_s=300.0, wind_speed_mps=0.0))
    tr = f.truth(np.arange(0.0, 300.0, 0.05))
    vg = np.linalg.norm(tr.v_ground_ned, axis=-1)
    np.testing.assert_allclose(vg, tr.airspeed, atol=1e-9)
    np.testing.assert_allclose(tr.flight_path, tr.air_flight_path, atol=1e-9)
    ad = frames.air_data(tr.R_body_from_ned, tr.v_ground_ned, tr.wind_ned)
    np.testing.assert_allclose(ad.v_ground_body, ad.v_air_body, atol=1e-12)
    # psi = chi where beta = 0 and the wings are level (in a banked turn the nose, raised by
    # alpha about the banked y axis, points off the track by about alpha sin(mu))
    level = (np.abs(tr.beta) < 1e-12) & (np.abs(tr.roll) < 1e-12)
    assert level.sum() > 2000
    np.testing.assert_allclose(frames.wrap_pi(tr.yaw - tr.course)[level], 0.0, atol=1e-9)
    np.testing.assert_allclose(tr.crab[level], 0.0, atol=1e-9)
    assert np.all(np.isnan(tr.wind_from_deg)) and np.all(tr.wind_speed == 0)
    # gamma_a = theta - alpha wings level
    np.testing.assert_allclose((tr.pitch - tr.alpha)[level], tr.air_flight_path[level], atol=1e-9)


def test_wind_veers_at_the_configured_rate():
    f = Flight(
        SimConfig(
            duration_s=600.0, wind_speed_mps=6.0, wind_from_deg=350.0, wind_veer_deg_per_min=12.0
        )
    )
    t = np.linspace(0.0, 600.0, 61)
    tr = f.truth(t)
    speed, from_deg = frames.meteo_from_wind_ned(tr.wind_ned)
    np.testing.assert_allclose(speed, 6.0, atol=1e-12)
    veer = np.degrees(np.unwrap(np.radians(from_deg)))
    np.testing.assert_allclose(np.diff(veer) / np.diff(t) * 60.0, 12.0, atol=1e-9)
    assert from_deg[0] == pytest.approx(350.0) and from_deg[-1] == pytest.approx(110.0)
    np.testing.assert_allclose(tr.wind_from_deg, from_deg, atol=1e-9)


def test_vertical_wind_changes_the_ground_flight_path_not_the_air_one():
    f = Flight(SimConfig(plan="straight", wind_speed_mps=0.0, wind_down_mps=1.0))
    tr = f.truth([10.0])
    assert tr.air_flight_path[0] == 0.0
    assert math.degrees(tr.flight_path[0]) == pytest.approx(-math.degrees(math.atan(1 / 22.0)))


def test_transitions_are_smooth():
    f = Flight(SimConfig())
    tr = f.truth(np.arange(0.0, 300.0, 0.01))
    # no step: from one 10 ms sample to the next, bank (up to 35 deg) and alpha move by well
    # under a degree, and the body rates (up to ~20 deg/s) by under half a degree per second
    assert np.degrees(np.abs(np.diff(tr.roll))).max() < 0.3
    assert np.degrees(np.abs(np.diff(tr.alpha))).max() < 0.01
    assert np.degrees(np.abs(np.diff(tr.omega_body, axis=0))).max() < 0.5


def test_alpha_rises_with_load_factor_from_trim(tour_truth):
    tr = tour_truth
    level = (np.abs(tr.roll) < 1e-12) & (np.abs(tr.air_flight_path) < 1e-12)
    np.testing.assert_allclose(np.degrees(tr.alpha[level]), 4.0, atol=1e-9)
    banked = np.abs(tr.bank_wind) > math.radians(20)
    n = 1.0 / np.cos(tr.bank_wind[banked])
    np.testing.assert_allclose(np.degrees(tr.alpha[banked]), -1.0 + 5.0 * n, atol=1e-9)


def test_a_lap_ends_where_its_height_began(tour: Flight):
    p = tour.profile.period_s
    tr = tour.truth([0.0, p, 2 * p])
    np.testing.assert_allclose(tr.alt_amsl_m, 684.0, atol=1e-6)
    assert tr.lap.tolist() == [0, 1, 2]


def test_equivalent_airspeed_uses_the_isa_density_of_the_altitude():
    # ISA table at 1000 m: density 1.1117 kg/m^3 (sea level 1.2250)
    f = Flight(SimConfig(home_alt_amsl_m=900.0, start_alt_agl_m=100.0))
    tr = f.truth([0.0])
    assert tr.alt_amsl_m[0] == 1000.0
    assert tr.eas[0] == pytest.approx(22.0 * math.sqrt(1.1117 / 1.2250), rel=2e-4)
    assert tr.temperature_k[0] == pytest.approx(281.65, abs=1e-6)
    assert tr.pressure_pa[0] == pytest.approx(89874.6, rel=1e-4)


def test_lat_lon_follow_the_ned_offset():
    f = Flight(SimConfig(plan="straight", wind_speed_mps=0.0, start_heading_deg=0.0))
    tr = f.truth([0.0, 100.0])
    north = tr.position_ned[1, 0] - tr.position_ned[0, 0]
    assert north == pytest.approx(2200.0, abs=1e-6)
    # one degree of latitude is about 111.32 km
    assert (tr.lat_deg[1] - tr.lat_deg[0]) * 111319.5 == pytest.approx(2200.0, rel=1e-4)
    assert tr.lon_deg[1] == pytest.approx(tr.lon_deg[0], abs=1e-12)


def test_profile_integral_matches_numerical_integration():
    segs = (
        Segment("a", 5.0),
        turn(90.0, 30.0, 20.0),
        Segment("b", 4.0, bank_deg=-10.0),
        Segment("c", 6.0),
    )
    prof = Profile(segs)
    t = np.linspace(0.0, 3 * prof.period_s, 20001)
    ch = prof(t)
    num = cumulative_simpson(ch.value[:, 0], x=t, initial=0.0)
    np.testing.assert_allclose(ch.tan_mu_integral, num, atol=1e-6)
    np.testing.assert_allclose(np.gradient(ch.value, t, axis=0), ch.rate, atol=2e-3)


def test_bad_configurations_are_refused_with_a_clear_message():
    with pytest.raises(ValueError, match="unknown plan 'loop'"):
        SimConfig(plan="loop")
    with pytest.raises(ValueError, match="wind_speed_mps"):
        SimConfig(wind_speed_mps=30.0)
    with pytest.raises(ValueError, match="transition"):
        Segment("short", 1.0)
    with pytest.raises(ValueError, match="flight times"):
        Flight().position_ned([-1.0])
