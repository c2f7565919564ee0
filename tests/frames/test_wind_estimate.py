"""The windowed wind estimator, held to flights whose wind is known by construction.

Two flights: a kinematic one built here from the frames core (coordinated turns at a known
bank, airspeed, alpha, beta and wind; the attitude from the wind-frame angles), and JSBSim's
(an independent flight-dynamics model flown by a small autopilot, in a wind set by
construction; see ``tests/support/jsbsim_flight.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

from mavframes import frames
from mavframes.frames.wind_estimate import (
    MODE_FIT,
    MODE_HEADING_APPROX,
    MODE_HELD_SCALE,
    MODE_NONE,
    WIND_ESTIMATE_MODES,
    OnlineWindEstimator,
    estimate_wind,
    heading_spread_deg,
)

G = 9.80665


def kinematic_flight(
    *,
    duration_s: float = 240.0,
    rate_hz: float = 25.0,
    airspeed_mps: float = 20.0,
    wind_speed_mps: float = 6.0,
    wind_from_deg: float = 250.0,
    wind_down_mps: float = 0.0,
    veer_deg_per_min: float = 0.0,
    k_true: float = 1.1,
    alpha0_deg: float = 4.0,
    beta_deg: float = 0.0,
    bank_deg: float = 30.0,
    straight_s: float = 30.0,
    climb_deg: float = 0.0,
    noise_mps: float = 0.0,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Straight for ``straight_s``, then a steady coordinated turn at ``bank_deg``.

    The air-relative course rate is ``g tan(mu) / V_a``; alpha grows with the load factor
    (``alpha0 / cos(mu)``); the attitude is ``R_body_from_wind(alpha, beta) @
    R_wind_from_ned(mu, gamma_a, chi_a)``. The measured airspeed is ``V_a / k_true``.
    """
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    mu = np.where(t < straight_s, 0.0, np.deg2rad(bank_deg))
    chi_a = np.cumsum(G * np.tan(mu) / airspeed_mps) / rate_hz
    gamma_a = np.full_like(t, np.deg2rad(climb_deg))
    alpha = np.deg2rad(alpha0_deg) / np.cos(mu)
    beta = np.full_like(t, np.deg2rad(beta_deg))
    R = frames.rot_body_from_wind(alpha, beta) @ frames.rot_body_from_ned(mu, gamma_a, chi_a)
    # The air velocity is V_a along i^w; in body axes V_a (ca cb, sb, sa cb).
    v_air_body = airspeed_mps * frames.rot_body_from_wind(alpha, beta)[..., :, 0]
    v_air_ned = frames.body_to_ned(R, v_air_body)
    wind = frames.wind_ned_from_meteo(
        wind_speed_mps, wind_from_deg + veer_deg_per_min * t / 60.0, wind_down_mps
    )
    v_ground = v_air_ned + wind
    airspeed = np.full_like(t, airspeed_mps / k_true)
    if noise_mps:
        rng = np.random.default_rng(seed)
        v_ground = v_ground + rng.normal(0.0, noise_mps, v_ground.shape)
        airspeed = airspeed + rng.normal(0.0, noise_mps, airspeed.shape)
    return dict(
        t=t,
        R=R,
        v_ground=v_ground,
        airspeed=airspeed,
        wind=wind,
        alpha=alpha,
        beta=beta,
        k=k_true,
        v_air_ned=v_air_ned,
        turn_s=2 * np.pi * airspeed_mps / (G * np.tan(np.deg2rad(bank_deg))),
        straight_s=straight_s,
    )


def horizontal_errors(est_wind: np.ndarray, true_wind: np.ndarray) -> tuple[float, float]:
    """RMS of the horizontal vector error [m/s] and the largest direction error [deg]."""
    e = est_wind[:, :2] - true_wind[:, :2]
    rms = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
    _, d_est = frames.meteo_from_wind_ned(est_wind)
    _, d_true = frames.meteo_from_wind_ned(true_wind)
    return rms, float(np.max(np.abs(frames.wrap_180_deg(d_est - d_true))))


@pytest.fixture(scope="module")
def jsbsim_steady():
    from support.jsbsim_flight import standard_flight

    return standard_flight()


@pytest.fixture(scope="module")
def jsbsim_veering():
    from support.jsbsim_flight import standard_flight

    return standard_flight(wind_veer_deg_per_min=10.0)


# --- the model is exact where its assumptions hold ------------------------------------------


def test_exact_with_the_true_air_direction():
    f = kinematic_flight()
    est = estimate_wind(
        f["t"], f["v_ground"], f["airspeed"], f["R"], alpha=f["alpha"], beta=f["beta"]
    )
    fit = est.mode == MODE_FIT
    assert fit.sum() > 0.7 * len(est)
    np.testing.assert_allclose(est.wind_ned[fit], f["wind"][fit], atol=1e-9)
    np.testing.assert_allclose(est.airspeed_scale[fit], f["k"], atol=1e-11)
    assert np.max(est.residual_mps[fit]) < 1e-4  # rounding of the running sums only


def test_sideslip_passed_in_is_used():
    f = kinematic_flight(beta_deg=3.0)
    T = 2 * f["turn_s"]  # windows of exactly two turns
    kw = dict(alpha=f["alpha"], window_s=T)
    with_beta = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"], beta=f["beta"], **kw)
    without = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"], **kw)
    fit = with_beta.mode == MODE_FIT
    np.testing.assert_allclose(with_beta.wind_ned[fit], f["wind"][fit], atol=1e-9)
    # 3 deg of sideslip left out turns d by 3 deg about the stability z axis, which the
    # 30 deg bank tilts: horizontally V_a sin(3 deg) cos(30 deg) ~ 0.9 m/s at 20 m/s. Over
    # whole turns that rotating error cannot be absorbed by the wind: it stays as residual,
    # and k shrinks by cos(3 deg).
    whole = f["t"] - T > f["straight_s"] + 0.1
    assert np.all(without.mode[whole] == MODE_FIT)
    expected = 20 * np.sin(np.deg2rad(3)) * np.cos(np.deg2rad(30))
    np.testing.assert_allclose(without.residual_mps[whole], expected, rtol=0.01)
    np.testing.assert_allclose(
        without.airspeed_scale[whole], f["k"] * np.cos(np.deg2rad(3)), rtol=1e-3
    )


def test_vertical_wind_fitted_in_a_climb_with_measured_alpha():
    f = kinematic_flight(wind_down_mps=-1.5, climb_deg=5.0)
    est = estimate_wind(
        f["t"], f["v_ground"], f["airspeed"], f["R"], alpha=f["alpha"], fit_vertical=True
    )
    fit = est.mode == MODE_FIT
    np.testing.assert_allclose(est.wind_ned[fit], f["wind"][fit], atol=1e-9)
    flat = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"], alpha=f["alpha"])
    assert np.all(flat.wind_ned[:, 2][flat.mode != MODE_NONE] == 0.0)  # by assumption


def test_attitude_as_euler_angles_gives_the_same_numbers():
    f = kinematic_flight(duration_s=120.0)
    phi, theta, psi = frames.euler_from_rot_body_from_ned(f["R"])
    a = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"])
    b = estimate_wind(f["t"], f["v_ground"], f["airspeed"], roll=phi, pitch=theta, yaw=psi)
    np.testing.assert_allclose(b.wind_ned, a.wind_ned, atol=1e-9, equal_nan=True)
    np.testing.assert_array_equal(b.mode, a.mode)


# --- against an independent least-squares solve ----------------------------------------------


def _lstsq_window(t, v, va, R, alpha, lo_t, hi_t, closed_hi):
    """Wind and k of one window by an explicit design matrix and numpy's lstsq."""
    sel = (t > lo_t) & ((t <= hi_t) if closed_hi else (t < hi_t))
    d = frames.body_to_ned(
        R[sel], np.broadcast_to([np.cos(alpha), 0.0, np.sin(alpha)], (sel.sum(), 3))
    )
    a = va[sel, None] * d
    rows = []
    for i in range(2):  # north, east rows: v_i = w_i + k a_i
        A = np.zeros((sel.sum(), 3))
        A[:, i] = 1.0
        A[:, 2] = a[:, i]
        rows.append((A, v[sel, i]))
    A = np.vstack([r[0] for r in rows])
    b = np.concatenate([r[1] for r in rows])
    x, res, *_ = np.linalg.lstsq(A, b, rcond=None)
    return x, np.sqrt(np.sum((A @ x - b) ** 2) / sel.sum())


@pytest.mark.parametrize("centred", [False, True])
def test_matches_an_explicit_least_squares_solve(centred):
    f = kinematic_flight(noise_mps=0.3, seed=3, duration_s=150.0)
    t, v, va, R = f["t"], f["v_ground"], f["airspeed"], f["R"]
    alpha, T = 0.03, 45.0
    est = estimate_wind(t, v, va, R, alpha=alpha, window_s=T, centred=centred)
    for i in (1500, 2000, 2600, 3700):  # in the turn; the last window runs off the end
        if centred:
            x, rms = _lstsq_window(t, v, va, R, alpha, t[i] - T / 2 - 1e-9, t[i] + T / 2, True)
        else:
            x, rms = _lstsq_window(t, v, va, R, alpha, t[i] - T, t[i], True)
        assert est.mode[i] == MODE_FIT
        np.testing.assert_allclose(est.wind_ned[i, :2], x[:2], atol=1e-7)
        assert est.airspeed_scale[i] == pytest.approx(x[2], abs=1e-9)
        assert est.residual_mps[i] == pytest.approx(rms, rel=1e-6)


# --- accuracy on both flights -----------------------------------------------------------------


@pytest.mark.parametrize("alpha", [0.0, np.deg2rad(3.0)])
def test_kinematic_steady_wind_after_one_turn(alpha):
    f = kinematic_flight(noise_mps=0.2, seed=1)
    est = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"], alpha=alpha)
    after = f["t"] >= f["straight_s"] + f["turn_s"]
    assert np.all(est.mode[after] == MODE_FIT)
    rms, dir_err = horizontal_errors(est.wind_ned[after], f["wind"][after])
    assert rms < 0.5 and dir_err < 5.0
    assert np.max(np.abs(est.airspeed_scale[after] - f["k"])) < 0.01


@pytest.mark.parametrize("alpha", [0.0, np.deg2rad(3.0)])
def test_jsbsim_steady_wind_after_one_turn(jsbsim_steady, alpha):
    J = jsbsim_steady
    # VFR_HUD-like input: the equivalent airspeed; k must come out as JSBSim's TAS / EAS.
    est = estimate_wind(J.t_s, J.v_ground_ned, J.eas_mps, J.R_body_from_ned, alpha=alpha)
    first_turn = np.flatnonzero(J.bank_cmd != 0.0)[0]
    t_one_turn = J.t_s[first_turn] + 2 * np.pi * 40.0 / (G * np.tan(np.deg2rad(30.0))) + 5.0
    after = J.t_s >= t_one_turn
    assert np.all(est.mode[after] == MODE_FIT)
    rms, dir_err = horizontal_errors(est.wind_ned[after], J.wind_ned[after])
    assert rms < 0.5 and dir_err < 5.0
    k_true = np.median(J.tas_mps / J.eas_mps)
    assert np.max(np.abs(est.airspeed_scale[after] - k_true)) < 0.015
    # With the estimated wind, |V_g - V_w| matches JSBSim's true airspeed.
    # the triangle check |V_g - V_w| - TAS (derive computes it as Residuals.airspeed_minus_tas_mps)
    res = np.linalg.norm(J.v_ground_ned[after] - est.wind_ned[after], axis=1) - J.tas_mps[after]
    assert np.sqrt(np.mean(res**2)) < 0.5


def _best_lag_s(t, est_wind, true_wind, sel):
    """The delay of the true wind direction that best matches the estimate, and that RMS."""
    _, d_est = frames.meteo_from_wind_ned(est_wind)
    d_true = np.unwrap(np.deg2rad(frames.meteo_from_wind_ned(true_wind)[1]))
    best = (np.nan, np.inf)
    for lag in np.arange(0.0, 45.0, 0.5):
        delayed = np.rad2deg(np.interp(t - lag, t, d_true))
        rms = float(np.sqrt(np.mean(frames.wrap_180_deg(d_est - delayed)[sel] ** 2)))
        if rms < best[1]:
            best = (float(lag), rms)
    return best


def test_kinematic_veering_wind_lags_half_the_window():
    # 10 min of circling at 20 deg bank while the wind veers 10 deg/min.
    f = kinematic_flight(
        duration_s=600.0,
        straight_s=10.0,
        bank_deg=20.0,
        veer_deg_per_min=10.0,
        noise_mps=0.2,
        seed=2,
    )
    T = 60.0
    causal = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"], window_s=T)
    centred = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"], window_s=T, centred=True)
    sel = (f["t"] > 90.0) & (f["t"] < 570.0)
    assert np.all(causal.mode[sel] == MODE_FIT) and np.all(centred.mode[sel] == MODE_FIT)
    lag, rms = _best_lag_s(f["t"], causal.wind_ned, f["wind"], sel)
    assert lag == pytest.approx(T / 2, abs=2.0) and rms < 1.0
    lag_c, rms_c = _best_lag_s(f["t"], centred.wind_ned, f["wind"], sel)
    assert lag_c == pytest.approx(0.0, abs=2.0) and rms_c < 1.0
    # The causal error against the wind now is the lag times the veer rate: 5 deg here.
    _, dir_err = horizontal_errors(causal.wind_ned[sel], f["wind"][sel])
    assert dir_err < 10.0 * (T / 2) / 60.0 + 1.5


def test_jsbsim_veering_wind_lags_half_the_window(jsbsim_veering):
    J = jsbsim_veering
    T = 60.0
    causal = estimate_wind(J.t_s, J.v_ground_ned, J.eas_mps, J.R_body_from_ned, window_s=T)
    centred = estimate_wind(
        J.t_s, J.v_ground_ned, J.eas_mps, J.R_body_from_ned, window_s=T, centred=True
    )
    sel = causal.heading_spread_deg > 270.0
    assert sel.sum() > 30 * 25
    lag, rms = _best_lag_s(J.t_s, causal.wind_ned, J.wind_ned, sel)
    assert lag == pytest.approx(T / 2, abs=3.0) and rms < 2.0
    sel_c = centred.heading_spread_deg > 270.0
    lag_c, rms_c = _best_lag_s(J.t_s, centred.wind_ned, J.wind_ned, sel_c)
    assert lag_c == pytest.approx(0.0, abs=3.0) and rms_c < 2.0


# --- fallbacks, gaps, NaN, bad input ----------------------------------------------------------


def test_straight_flight_falls_back_to_the_heading_approximation():
    f = kinematic_flight(k_true=1.0, alpha0_deg=0.0)
    est = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"], window_s=20.0, min_samples=5)
    straight = (f["t"] < f["straight_s"]) & (est.n_samples >= 5)
    assert np.all(est.mode[straight] == MODE_HEADING_APPROX)
    assert np.all(est.heading_spread_deg[straight] < 1e-3)
    assert np.all(est.airspeed_scale[straight] == 1.0)
    # In straight, unslipped flight with a true airspeed the approximation is the truth.
    np.testing.assert_allclose(est.wind_ned[straight], f["wind"][straight], atol=1e-9)
    # And it is the window mean of the frames core's approximation.
    psi = frames.euler_from_rot_body_from_ned(f["R"])[2]
    per_sample = frames.wind_ned_from_heading_approx(f["v_ground"], psi, f["airspeed"])
    i = np.flatnonzero(straight)[-1]
    in_window = (f["t"] > f["t"][i] - 20.0) & (f["t"] <= f["t"][i])
    np.testing.assert_allclose(est.wind_ned[i], per_sample[in_window].mean(axis=0), atol=1e-9)


def test_the_heading_approximation_uses_the_prior_scale():
    f = kinematic_flight(k_true=1.1, alpha0_deg=0.0)
    straight = f["t"] < f["straight_s"]
    est = estimate_wind(
        f["t"], f["v_ground"], f["airspeed"], f["R"], window_s=20.0, airspeed_scale_prior=1.1
    )
    ok = straight & (est.mode == MODE_HEADING_APPROX)
    assert ok.sum() > 100
    np.testing.assert_allclose(est.wind_ned[ok], f["wind"][ok], atol=1e-9)
    assert np.all(est.airspeed_scale[ok] == 1.1)


def test_heading_spread_of_evenly_filled_arcs():
    for width in (0.0, 10.0, 45.0, 90.0, 180.0, 270.0, 330.0, 360.0):
        chi = np.deg2rad(np.linspace(-width / 2, width / 2, 20001) + 37.0)
        r = np.hypot(np.mean(np.cos(chi)), np.mean(np.sin(chi)))
        assert heading_spread_deg(r) == pytest.approx(width, abs=0.2)
    assert np.isnan(heading_spread_deg(np.nan))


def test_the_spread_reported_grows_through_the_turn():
    f = kinematic_flight(alpha0_deg=0.0)
    est = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"], window_s=1000.0)
    # A window from the start: straight (0 deg of heading), then the turn.
    half_turn = f["straight_s"] + f["turn_s"] / 2
    i = np.searchsorted(f["t"], half_turn)
    # Headings: 30 s at 0 deg, then evenly over 0..180: a lopsided arc, less than 180.
    assert 90.0 < est.heading_spread_deg[i] < 180.0
    assert est.heading_spread_deg[np.searchsorted(f["t"], 10.0)] < 1e-3
    assert est.heading_spread_deg[-1] > 300.0


def test_too_few_samples_give_nan_with_mode_none():
    f = kinematic_flight(duration_s=60.0)
    est = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"], min_samples=10)
    assert np.all(est.mode[:9] == MODE_NONE)
    assert np.all(np.isnan(est.wind_ned[:9])) and np.all(np.isnan(est.airspeed_scale[:9]))
    assert np.all(np.isnan(est.residual_mps[:9]))
    np.testing.assert_array_equal(est.n_samples[:9], np.arange(1, 10))
    assert est.mode[9] == MODE_HEADING_APPROX
    assert WIND_ESTIMATE_MODES[MODE_NONE] == "none"
    assert WIND_ESTIMATE_MODES[MODE_FIT] == "fit"
    assert WIND_ESTIMATE_MODES[MODE_HEADING_APPROX] == "heading_approx"


def test_a_time_gap_empties_the_window():
    f = kinematic_flight(duration_s=200.0)
    t = f["t"].copy()
    t[t >= 100.0] += 120.0  # 2 min without data
    est = estimate_wind(t, f["v_ground"], f["airspeed"], f["R"], window_s=60.0, min_samples=10)
    after = np.flatnonzero(t >= 220.0)
    assert np.all(est.mode[after[:9]] == MODE_NONE)
    np.testing.assert_array_equal(est.n_samples[after[:9]], np.arange(1, 10))
    assert est.mode[after[-1]] == MODE_FIT


def test_invalid_samples_are_left_out_exactly():
    f = kinematic_flight(noise_mps=0.2, seed=5, duration_s=150.0)
    t, v, va, R = f["t"], f["v_ground"].copy(), f["airspeed"].copy(), f["R"].copy()
    rng = np.random.default_rng(9)
    bad = np.zeros(len(t), bool)
    bad[rng.choice(len(t), 300, replace=False)] = True
    kinds = rng.integers(0, 4, len(t))
    v[bad & (kinds == 0), 1] = np.nan
    va[bad & (kinds == 1)] = np.nan
    R[bad & (kinds == 2), 2, 0] = np.nan
    va[bad & (kinds == 3)] = 2.0  # below min_airspeed: on the ground or pitot noise
    est = estimate_wind(t, v, va, R, window_s=40.0)
    ref = estimate_wind(t[~bad], v[~bad], va[~bad], R[~bad], window_s=40.0)
    good = ~bad
    np.testing.assert_allclose(est.wind_ned[good], ref.wind_ned, atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(
        est.airspeed_scale[good], ref.airspeed_scale, atol=1e-9, equal_nan=True
    )
    np.testing.assert_array_equal(est.n_samples[good], ref.n_samples)
    np.testing.assert_array_equal(est.mode[good], ref.mode)


def test_an_impossible_scale_is_rejected():
    # An airspeed reading three times too low is no pitot calibration: k = 3 is refused.
    f = kinematic_flight(k_true=3.0)
    est = estimate_wind(f["t"], f["v_ground"], f["airspeed"], f["R"])
    assert np.all(est.mode[est.n_samples >= 10] == MODE_HEADING_APPROX)
    loose = estimate_wind(
        f["t"],
        f["v_ground"],
        f["airspeed"],
        f["R"],
        alpha=f["alpha"],
        airspeed_scale_bounds=(0.5, 4.0),
    )
    fit = loose.mode == MODE_FIT
    assert fit.sum() > 0.7 * len(f["t"])
    np.testing.assert_allclose(loose.airspeed_scale[fit], 3.0, atol=1e-9)


def test_bad_input_is_refused_with_a_message():
    f = kinematic_flight(duration_s=10.0)
    t, v, va, R = f["t"], f["v_ground"], f["airspeed"], f["R"]
    with pytest.raises(ValueError, match="non-decreasing"):
        estimate_wind(t[::-1], v, va, R)
    t_nan = t.copy()
    t_nan[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        estimate_wind(t_nan, v, va, R)
    with pytest.raises(ValueError, match="shapes"):
        estimate_wind(t, v[:-1], va, R)
    with pytest.raises(ValueError, match="either"):
        estimate_wind(t, v, va, R, roll=t, pitch=t, yaw=t)
    with pytest.raises(ValueError, match="missing"):
        estimate_wind(t, v, va, roll=t, pitch=t)
    with pytest.raises(ValueError, match="alpha must be"):
        estimate_wind(t, v, va, R, alpha=np.zeros(5))


# --- the online form --------------------------------------------------------------------------


def _feed(online, t, v, va, R, alpha=0.0):
    rows = [online.update(t[i], v[i], va[i], R[i], alpha=alpha) for i in range(len(t))]
    return {
        name: np.concatenate([getattr(r, name) for r in rows])
        for name in (
            "wind_ned",
            "airspeed_scale",
            "heading_spread_deg",
            "residual_mps",
            "n_samples",
            "mode",
        )
    }


def test_online_matches_the_batch_causal_estimate(monkeypatch):
    f = kinematic_flight(noise_mps=0.2, seed=4, duration_s=90.0, straight_s=20.0)
    t, v, va, R = f["t"].copy(), f["v_ground"].copy(), f["airspeed"].copy(), f["R"]
    t[t >= 55.0] += 40.0  # a gap longer than the window
    v[::37, 0] = np.nan
    va[::53] = 1.0
    kw = dict(window_s=25.0, min_samples=12)
    batch = estimate_wind(t, v, va, R, alpha=0.04, **kw)
    monkeypatch.setattr(OnlineWindEstimator, "RESYNC_EVERY", 500)  # resync several times
    online = _feed(OnlineWindEstimator(**kw), t, v, va, R, alpha=0.04)
    np.testing.assert_array_equal(online["mode"], batch.mode)
    np.testing.assert_array_equal(online["n_samples"], batch.n_samples)
    for name in ("wind_ned", "airspeed_scale", "residual_mps"):
        np.testing.assert_allclose(
            online[name], getattr(batch, name), atol=1e-7, rtol=0, equal_nan=True, err_msg=name
        )
    # Near 0 the spread is sqrt-sensitive to rounding of the mean resultant length.
    np.testing.assert_allclose(
        online["heading_spread_deg"], batch.heading_spread_deg, atol=1e-3, rtol=0, equal_nan=True
    )
    assert set(np.unique(batch.mode)) == {MODE_NONE, MODE_FIT, MODE_HEADING_APPROX}


def test_online_starts_afresh_when_time_goes_back():
    f = kinematic_flight(duration_s=20.0)
    online = OnlineWindEstimator(window_s=60.0)
    for i in range(len(f["t"])):
        online.update(f["t"][i], f["v_ground"][i], f["airspeed"][i], f["R"][i])
    r = online.update(0.0, f["v_ground"][0], f["airspeed"][0], f["R"][0])
    assert r.n_samples[0] == 1 and r.mode[0] == MODE_NONE
    with pytest.raises(ValueError, match="finite"):
        online.update(np.nan, f["v_ground"][0], f["airspeed"][0], f["R"][0])


def test_the_fitted_scale_is_held_where_the_window_is_not_well_posed():
    # The measured airspeed reads 1/1.1 of the truth: the plain heading approximation (prior
    # k = 1) is ~2 m/s off; once a turn has fitted k, the straight rows near it use that k.
    f = kinematic_flight(noise_mps=0.1, seed=2, duration_s=120.0, straight_s=40.0, k_true=1.1)
    t, v, va, R = f["t"], f["v_ground"], f["airspeed"], f["R"]
    kw = dict(alpha=0.07, window_s=30.0, centred=True)
    plain = estimate_wind(t, v, va, R, **kw)
    held = estimate_wind(t, v, va, R, hold_s=20.0, **kw)
    fit = plain.mode == MODE_FIT
    assert (plain.mode == MODE_HEADING_APPROX).any() and fit.any()
    np.testing.assert_array_equal(held.wind_ned[fit], plain.wind_ned[fit])
    now_held = held.mode == MODE_HELD_SCALE
    first_fit = np.flatnonzero(fit)[0]
    # Only heading-approximation rows within 20 s of a fit, with that fit's k.
    assert now_held.any() and np.all(plain.mode[now_held] == MODE_HEADING_APPROX)
    assert np.all(t[first_fit] - t[now_held] <= 20.0 + 1e-9)
    assert np.all(held.airspeed_scale[now_held] == plain.airspeed_scale[first_fit])
    assert abs(plain.airspeed_scale[first_fit] - 1.1) < 0.02
    far = (plain.mode == MODE_HEADING_APPROX) & (t[first_fit] - t > 20.0)
    assert far.any() and np.all(held.mode[far] == MODE_HEADING_APPROX)
    # The held-scale wind is the window mean of the frames core's heading approximation with k
    # (to 1 mm/s: the sums take sqrt(k^2 V^2 - v_d^2) as k sqrt(V^2 - v_d^2), and v_d is noise).
    i = np.flatnonzero(now_held)[len(np.flatnonzero(now_held)) // 2]
    win = np.abs(t - t[i]) <= 15.0
    _, _, psi = frames.euler_from_rot_body_from_ned(R[win])
    k = held.airspeed_scale[i]
    w_h = frames.wind_ned_from_heading_approx(v[win], psi, k * va[win])
    np.testing.assert_allclose(held.wind_ned[i], w_h.mean(axis=0), atol=1e-3)
    r = w_h[:, :2] - w_h[:, :2].mean(axis=0)
    assert held.residual_mps[i] == pytest.approx(np.sqrt(np.mean(np.sum(r**2, axis=1))), abs=1e-3)
    # And it is far closer to the truth than the unscaled approximation it replaces.
    err_held = np.linalg.norm(held.wind_ned[now_held, :2] - f["wind"][now_held, :2], axis=1)
    err_appr = np.linalg.norm(plain.wind_ned[now_held, :2] - f["wind"][now_held, :2], axis=1)
    assert err_held.mean() < 0.3 and err_appr.mean() > 1.0


def test_online_hold_matches_the_batch_causal_hold():
    f = kinematic_flight(noise_mps=0.2, seed=4, duration_s=100.0, straight_s=10.0)
    t, v, va, R = f["t"].copy(), f["v_ground"], f["airspeed"], f["R"]
    t[t >= 60.0] += 40.0  # after the gap the window restarts: not well posed, the fit is held
    kw = dict(window_s=25.0, hold_s=45.0)
    batch = estimate_wind(t, v, va, R, alpha=0.04, **kw)
    assert (batch.mode == MODE_HELD_SCALE).any()
    online = _feed(OnlineWindEstimator(**kw), t, v, va, R, alpha=0.04)
    np.testing.assert_array_equal(online["mode"], batch.mode)
    for name in ("wind_ned", "airspeed_scale", "residual_mps"):
        np.testing.assert_allclose(
            online[name], getattr(batch, name), atol=1e-7, rtol=0, equal_nan=True, err_msg=name
        )
