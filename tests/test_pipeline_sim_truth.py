"""The replay pipeline against the built-in simulator's truth (known by construction).

The simulator builds the attitude from alpha and beta, so every derived angle has an exact
answer. What separates the pipeline's result from it is only the telemetry: ATTITUDE's float32
angles (1e-7 rad), LOCAL_POSITION_NED's float32 velocities, VFR_HUD's float airspeed (EAS) and
WIND's float32 direction and speed. Those bound the errors at a few thousandths of a degree and
a millimetre per second; the tolerances below (0.01 deg, 0.005 m/s) leave a margin of about 3x
over the largest error measured, and would catch any convention slip (a sign, a frame, a
from/toward mix-up gives errors of degrees or metres per second).
"""

from __future__ import annotations

import numpy as np
import pytest

from mavframes import frames
from mavframes.pipeline import read_log
from mavframes.sim import SimConfig, write_tlog
from mavframes.tables import WIND_SOURCES

ANGLE_TOL_DEG = 0.01
SPEED_TOL_MPS = 0.005


@pytest.fixture(scope="module", params=[(8.0, 300.0, 0.0), (0.0, 0.0, 0.0), (6.0, 90.0, 10.0)])
def sim_flight(request, tmp_path_factory):
    speed, from_deg, veer = request.param
    cfg = SimConfig(
        duration_s=300.0, wind_speed_mps=speed, wind_from_deg=from_deg, wind_veer_deg_per_min=veer
    )
    path = tmp_path_factory.mktemp("sim") / "flight.tlog"
    res = write_tlog(path, config=cfg, extra_streams=True)
    return cfg, res.truth[cfg.sysid], read_log(path)


def _max_angle_err_deg(a, b):
    return float(np.max(np.abs(np.rad2deg(frames.wrap_pi(a - b)))))


def test_every_angle_and_speed_matches_the_truth(sim_flight):
    cfg, truth, flight = sim_flight
    (d,) = flight.vehicles
    assert len(d) == len(truth.t_s)
    np.testing.assert_allclose(d.aligned.t_boot_s, truth.t_boot_s, atol=1e-9)
    for name in ("alpha", "beta", "course", "crab", "flight_path", "air_flight_path"):
        ours, true = getattr(d, name), getattr(truth, name)
        assert np.isfinite(ours).all(), name
        assert _max_angle_err_deg(ours, true) < ANGLE_TOL_DEG, name
    assert np.max(np.abs(d.airspeed_tas - truth.airspeed)) < SPEED_TOL_MPS
    assert (
        np.max(np.abs(d.groundspeed_3d - np.linalg.norm(truth.v_ground_ned, axis=1)))
        < SPEED_TOL_MPS
    )
    np.testing.assert_allclose(d.v_air_body, truth.v_air_body, atol=SPEED_TOL_MPS)
    # The reported EAS turned into TAS with SCALED_PRESSURE's density gives the true airspeed.
    assert np.max(np.abs(d.airspeed_reported_tas - truth.airspeed)) < 0.01


def test_wind_and_its_direction(sim_flight):
    cfg, truth, flight = sim_flight
    (d,) = flight.vehicles
    np.testing.assert_allclose(d.wind_ned, truth.wind_ned, atol=SPEED_TOL_MPS)
    if cfg.wind_speed_mps == 0:
        assert np.isnan(d.wind_from_deg).all()  # calm: no direction, not a made-up 0
        np.testing.assert_allclose(d.airspeed_tas, d.groundspeed_3d, atol=SPEED_TOL_MPS)
        return
    assert (d.wind_source == WIND_SOURCES.index("WIND")).all()
    # WIND comes at 4 Hz: a veering wind moves by veer * 0.25 s between samples, which the
    # interpolation follows except at the log's last sample (held there).
    tol_deg = 0.01 + cfg.wind_veer_deg_per_min / 60.0 * 0.25
    err = _max_angle_err_deg(np.deg2rad(d.wind_from_deg), np.deg2rad(truth.wind_from_deg))
    assert err < tol_deg
    # The wind "from" cfg.wind_from_deg blows toward the opposite direction.
    toward = np.rad2deg(np.arctan2(d.wind_ned[0, 1], d.wind_ned[0, 0]))
    assert abs(frames.wrap_180_deg(toward - (cfg.wind_from_deg + 180.0))) < 0.01


def test_the_estimate_recovers_the_wind_after_a_full_turn(sim_flight):
    """The wind estimate (no WIND message used) after the tour's opening 360 deg turn.

    The estimator assumes no sideslip; the tour flies two deliberate +-6 deg slips. Rows whose
    centred 60 s window holds no slip are coordinated flight, where the requirement (0.5 m/s
    RMS, 5 deg) applies; rows whose window holds a slip are bounded by the slip's own bias,
    V_a sin(beta) = 2.3 m/s at most, and averaging keeps them well inside it.
    """
    cfg, truth, flight = sim_flight
    (d,) = flight.vehicles
    est = d.wind_estimate.wind_ned
    t = truth.t_s
    turned = np.abs(np.unwrap(truth.air_course) - truth.air_course[0]) >= 2 * np.pi
    after = t >= t[np.argmax(turned)]
    slip_t = t[np.abs(truth.beta) > np.deg2rad(0.5)]
    near_slip = np.abs(t[:, None] - slip_t[None, ::5]).min(axis=1) <= 30.0
    coordinated, slipping = after & ~near_slip, after & near_slip
    assert coordinated.sum() > 500 and slipping.sum() > 500
    err = np.linalg.norm(est[:, :2] - truth.wind_ned[:, :2], axis=1)
    assert np.sqrt(np.mean(err[coordinated] ** 2)) < 0.5
    bound = cfg.airspeed_mps * np.sin(np.max(np.abs(truth.beta)))
    assert np.max(err[slipping]) < bound
    if cfg.wind_speed_mps > 0:
        _, from_est = frames.meteo_from_wind_ned(est[coordinated])
        d_from = frames.wrap_180_deg(from_est - truth.wind_from_deg[coordinated])
        assert np.sqrt(np.mean(d_from**2)) < 5.0
