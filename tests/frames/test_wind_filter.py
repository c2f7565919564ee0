"""The recursive wind estimator (:mod:`mavframes.frames.wind_filter`) on flights of known wind.

The flights are the built-in kinematic simulator's (``mavframes.sim.flight``), whose wind,
attitude and airspeed are exact by construction, sampled at 25 Hz and fed to the filter directly
(no telemetry rounding) with seeded noise: 0.1 m/s per axis on the ground velocity (a GPS's
velocity noise) and 0.2 m/s on the airspeed, whose scale is off by a known factor. The
whole-pipeline tests (tlog -> derive) are in ``tests/test_pipeline_wind.py``.

Tolerances (the issue's goals, after the first 120 s, per horizontal axis):

* smoothed (replay) RMS <= 0.3 m/s and causal (live) RMS <= 0.5 m/s on every flight. What is
  left at these figures is the part of the wind no estimator can see: turbulence faster than
  the filter's time constant (~5 s), and in the causal filter the lag behind a veering wind and
  the drift across the track during a slip, when the sideslip cannot be fused.
* airspeed scale within 0.5 % of the truth, and within 3 of its own sigmas, at the end of a
  20-minute flight (12 or more turns). The scale is only seen in turns, where the air velocity
  turns under a wind that should stay put; the turbulence's slow gusts (0.3 m/s RMS, periods
  up to 60 s) move the wind during each turn by about 0.1 m/s, 0.5 % of the airspeed, and that
  averages down only with the number of turns (600-s flights measured 0.6-0.7 % on the slip
  flights, whose skidding turn teaches nothing).
"""

from __future__ import annotations

import numpy as np
import pytest

from mavframes.frames import wind_filter as wf
from mavframes.frames.atmosphere import G0
from mavframes.sim.config import SimConfig
from mavframes.sim.flight import Flight

SCALE_ERROR = 1.03  # the measured TAS reads 3 % high: the true k is 1 / 1.03
SKIP_S = 120.0

#: Flights of the accuracy goals: name -> simulator settings (22 m/s, 1,100 m AMSL).
FLIGHTS = {
    # survey box, 60-90 s legs, 90 deg turns, in a strong steady wind
    "box_12mps": dict(plan="box", wind_speed_mps=12.0, wind_from_deg=240.0),
    # the box in a wind veering 22 deg/min while its speed swings +-2 m/s, light turbulence
    "box_veer": dict(
        plan="box",
        wind_speed_mps=9.0,
        wind_veer_deg_per_min=22.0,
        wind_swing_mps=2.0,
        wind_swing_period_s=240.0,
        turbulence_mps=0.3,
    ),
    # the box with steady-heading slips of +6, -8, +5 deg and a skidding turn, turbulence
    "box_slips": dict(
        plan="box_slips", wind_speed_mps=10.0, wind_from_deg=300.0, turbulence_mps=0.3
    ),
    # the slips in a veering, swinging wind
    "slips_veer": dict(
        plan="box_slips",
        wind_speed_mps=9.0,
        wind_veer_deg_per_min=-22.0,
        wind_swing_mps=2.0,
        wind_swing_period_s=240.0,
        turbulence_mps=0.3,
    ),
    # the default tour (full turns, climb, +-6 deg slips) in a wind veering 20 deg/min
    "tour_veer": dict(plan="tour", wind_speed_mps=8.0, wind_veer_deg_per_min=20.0),
}


def _fly(duration_s: float = 1200.0, seed: int = 1, **kw):
    c = SimConfig(duration_s=duration_s, home_alt_amsl_m=1100.0, **kw)
    flight = Flight(c)
    tr = flight.truth(np.arange(0.0, duration_s, 0.04))
    rng = np.random.default_rng(seed)
    v = tr.v_ground_ned + rng.normal(0.0, 0.1, (len(tr), 3))
    tas = tr.airspeed * SCALE_ERROR + rng.normal(0.0, 0.2, len(tr))
    imb = wf.lateral_imbalance_mps2(tr.roll, tr.pitch, tr.omega_body, tas)
    names = np.array([s.name for s in flight.segments])[tr.segment]
    return tr, v, tas, imb, names


@pytest.fixture(scope="module")
def flights():
    return {name: _fly(**kw) for name, kw in FLIGHTS.items()}


@pytest.fixture(scope="module")
def estimates(flights):
    out = {}
    for name, (tr, v, tas, imb, _) in flights.items():
        out[name] = {
            smooth: wf.filter_wind(tr.t_s, v, tas, tr.R_body_from_ned, imb, smooth=smooth)
            for smooth in (False, True)
        }
    return out


def _rms(est, tr):
    m = tr.t_s >= SKIP_S
    err = est.wind_ned[m, :2] - tr.wind_ned[m, :2]
    return np.sqrt(np.mean(err**2, axis=0))


@pytest.mark.parametrize("name", FLIGHTS)
def test_smoothed_wind_within_0p3_per_axis(name, flights, estimates):
    tr = flights[name][0]
    rms = _rms(estimates[name][True], tr)
    assert np.all(rms <= 0.3), f"{name}: smoothed RMS {rms} m/s"


@pytest.mark.parametrize("name", FLIGHTS)
def test_causal_wind_within_0p5_per_axis(name, flights, estimates):
    tr = flights[name][0]
    rms = _rms(estimates[name][False], tr)
    assert np.all(rms <= 0.5), f"{name}: causal RMS {rms} m/s"


@pytest.mark.parametrize("name", FLIGHTS)
def test_airspeed_scale(name, estimates):
    est = estimates[name][True]
    k, sk = est.airspeed_scale[-1], est.airspeed_scale_sigma[-1]
    err = k * SCALE_ERROR - 1.0
    assert abs(err) <= 0.005, f"{name}: k off by {err:.2%}"
    assert abs(err) <= 3.0 * sk, f"{name}: k off by {err:.2%}, sigma {sk:.2%}"


@pytest.mark.parametrize("name", ["box_12mps", "slips_veer"])
def test_sigma_covers_the_error(name, flights, estimates):
    """The covariance is an honest quality figure: 95 % of rows within 2 sigma or better."""
    tr = flights[name][0]
    est = estimates[name][True]
    m = tr.t_s >= SKIP_S
    z = np.abs(est.wind_ned[m, :2] - tr.wind_ned[m, :2]) / est.wind_sigma_ned[m, :2]
    assert np.mean(z <= 2.0) >= 0.95


def test_slips_are_not_fused_and_coast(flights, estimates):
    tr, v, tas, imb, names = flights["box_slips"]
    est = estimates["box_slips"][False]
    slipping = np.char.startswith(names.astype(str), "sideslip") | np.char.startswith(
        names.astype(str), "skid_turn"
    )
    # inside each slip (past its 3 s entry) the rows are judged uncoordinated ...
    core = slipping & (np.abs(tr.beta) > np.deg2rad(4.0))
    assert not est.coordinated[core].any()
    # ... and the estimate coasts once the sideslip has been missing for coast_s
    assert est.coasting[core].mean() > 0.7
    # straight legs and coordinated turns, away from the slips, do not coast
    calm = ~slipping & (tr.t_s > 20.0)
    far = np.convolve(slipping, np.ones(200), mode="same") == 0  # 8 s from any slip
    assert est.coasting[calm & far].mean() < 0.01
    # and the slip does not bias the smoothed wind: within 0.3 m/s where a bias of
    # V sin(beta) = 1.9-3.1 m/s would show if beta = 0 were fused
    sm = estimates["box_slips"][True]
    err = np.linalg.norm(sm.wind_ned[core, :2] - tr.wind_ned[core, :2], axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.4


def test_fusing_the_slips_would_bias_it(flights):
    """Control: without the coordination test the same flight's slips bias the wind."""
    tr, v, tas, imb, names = flights["box_slips"]
    est = wf.filter_wind(tr.t_s, v, tas, tr.R_body_from_ned, 0.0, smooth=True)
    core = np.abs(tr.beta) > np.deg2rad(4.0)
    err = np.linalg.norm(est.wind_ned[core, :2] - tr.wind_ned[core, :2], axis=1)
    assert np.sqrt(np.mean(err**2)) > 1.0


def test_lateral_imbalance_hand_worked():
    # coordinated turn at 30 deg bank, 20 m/s: psi_dot = g tan(30) / 20, level
    phi = np.deg2rad(30.0)
    r_dot = G0 * np.tan(phi) / 20.0
    omega = np.array([[0.0, r_dot * np.sin(phi), r_dot * np.cos(phi)]])
    assert wf.lateral_imbalance_mps2([phi], [0.0], omega, [20.0])[0] == pytest.approx(
        0.0, abs=1e-12
    )
    # steady-heading slip: 7 deg of bank, no turn
    phi = np.deg2rad(7.0)
    got = wf.lateral_imbalance_mps2([phi], [0.0], np.zeros((1, 3)), [20.0])[0]
    assert got == pytest.approx(-G0 * np.tan(phi))


def test_cross_track_wind_observable_on_a_straight_leg():
    """Straight and level only: the sideslip gives the wind across the track, the airspeed
    (with a known scale) the wind along it; without the sideslip the cross wind is unknown."""
    tr, v, tas, imb, _ = _fly(
        duration_s=120.0, plan="straight", wind_speed_mps=8.0, wind_from_deg=300.0
    )
    tas = tas / SCALE_ERROR
    cfg = wf.WindFilterConfig(initial_scale_sigma=1e-4)
    est = wf.filter_wind(tr.t_s, v, tas, tr.R_body_from_ned, imb, config=cfg)
    m = tr.t_s > 30.0
    err = est.wind_ned[m, :2] - tr.wind_ned[m, :2]
    assert np.sqrt(np.mean(err**2, axis=0)).max() < 0.15
    # all uncoordinated: the cross-track (east, the flight heads north) sigma only grows
    blind = wf.filter_wind(tr.t_s, v, tas, tr.R_body_from_ned, 10.0, config=cfg)
    assert blind.wind_sigma_ned[-1, 1] > 3.0 * est.wind_sigma_ned[-1, 1]
    assert blind.coasting[m].all()


def test_gating_rejects_an_airspeed_glitch(flights):
    tr, v, tas, imb, _ = flights["box_12mps"]
    bad = tas.copy()
    glitch = (tr.t_s > 300.0) & (tr.t_s < 303.0)
    bad[glitch] += 8.0  # a pitot glitch of 8 m/s for 3 s
    ref = wf.filter_wind(tr.t_s, v, tas, tr.R_body_from_ned, imb)
    got = wf.filter_wind(tr.t_s, v, bad, tr.R_body_from_ned, imb)
    near = (tr.t_s > 300.0) & (tr.t_s < 320.0)
    shift = np.linalg.norm(got.wind_ned[near, :2] - ref.wind_ned[near, :2], axis=1)
    assert shift.max() < 0.2  # fused, 8 m/s of airspeed error would move the wind metres


def test_online_equals_batch_in_any_batches(flights):
    tr, v, tas, imb, _ = flights["box_slips"]
    n = 6000
    ref = wf.filter_wind(tr.t_s[:n], v[:n], tas[:n], tr.R_body_from_ned[:n], imb[:n])
    on = wf.OnlineWindFilter()
    rng = np.random.default_rng(3)
    cuts = np.unique(np.concatenate([[0, n], rng.integers(0, n, 400), [1, 2, 3]]))
    parts = [
        on.update_many(tr.t_s[a:b], v[a:b], tas[a:b], tr.R_body_from_ned[a:b], imb[a:b])
        for a, b in zip(cuts[:-1], cuts[1:], strict=True)
    ]
    for f in ("wind_ned", "wind_sigma_ned", "airspeed_scale", "airspeed_scale_sigma", "mode"):
        got = np.concatenate([getattr(p, f) for p in parts])
        np.testing.assert_allclose(got, getattr(ref, f), rtol=0, atol=1e-12, err_msg=f)
    assert np.isfinite(ref.wind_ned[300:]).all()  # from 10 s on (airborne_confirm_s)


def test_online_restarts_after_a_reboot(flights):
    tr, v, tas, imb, _ = flights["box_12mps"]
    n = 1500
    t2 = np.concatenate([tr.t_s[:n], tr.t_s[:n]])  # the clock starts over
    idx = np.concatenate([np.arange(n), np.arange(n)])
    on = wf.OnlineWindFilter()
    got = on.update_many(t2, v[idx], tas[idx], tr.R_body_from_ned[idx], imb[idx])
    ref = wf.filter_wind(tr.t_s[:n], v[:n], tas[:n], tr.R_body_from_ned[:n], imb[:n])
    np.testing.assert_allclose(got.wind_ned[n:], ref.wind_ned, atol=1e-12)


def test_rejects_times_out_of_order():
    with pytest.raises(ValueError, match="non-decreasing"):
        wf.filter_wind([1.0, 0.0], np.zeros((2, 3)), [20.0, 20.0], np.tile(np.eye(3), (2, 1, 1)))
