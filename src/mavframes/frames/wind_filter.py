"""Recursive wind and airspeed-scale estimator: an extended Kalman filter and its RTS smoother.

Model
-----
State ``x = (w_n, w_e, k)``: the horizontal wind (NED, toward) [m/s] and the airspeed scale
factor ``k`` (``V_a,true = k * TAS_measured``; it absorbs a pitot's calibration error and any
error of the EAS/CAS -> TAS conversion). The vertical wind is taken as 0: with the airspeed
magnitude and the sideslip as the only air-data measurements it is not observable (it would
need a measured angle of attack, which the estimator does not use so that it stays independent
of the autopilot's own air data).

* **Process**: a random walk. Between two filter steps ``dt`` apart each wind axis wanders by
  ``wind_walk_mps_per_sqrt_s * sqrt(dt)`` (1 sigma) and ``k`` by
  ``scale_walk_per_sqrt_s * sqrt(dt)``: the rate at which the filter lets the wind change. The
  default 0.2 m/s/sqrt(s) lets it wander 1.5 m/s in a minute (1 sigma), enough to follow a wind
  that veers 20 deg/min at 10 m/s (3.5 m/s per minute, a ramp the smoother follows without lag).
* **Airspeed magnitude** (the family of Beard & McLain ch. 8's GPS-smoothing filter, PX4's
  airspeed-selector wind estimator and ArduPilot EKF3's ``FuseAirspeed``):
  ``|v_ground_ned - w| - k TAS = 0``, with the 3-D ground velocity and ``w_d = 0``.
* **Synthetic sideslip** (EKF3's ``FuseSideslip``, PX4's beta fusion): in coordinated flight
  the air velocity has no component along the body y axis, ``y_b . (v_ground_ned - w) /
  |v_ground_ned - w| = 0`` (``y_b`` the body y axis in NED). On a straight leg the airspeed
  magnitude sees only the wind along the track; the sideslip sees the wind across it.
  Neither measurement depends on the angle of attack.
* **Coordination**: the sideslip is fused only while the flight is coordinated. A steady-heading
  slip shows as a bank without the matching turn rate; a skidding or slipping turn as a turn
  rate that is not the bank's. The imbalance ``TAS * psi_dot - g tan(phi)`` [m/s^2] (with
  ``psi_dot = (q sin phi + r cos phi) / cos theta`` from the body rates) is the lateral
  acceleration the bank does not explain; with the log's lateral specific force (IMU y
  acceleration) it is checked too. Both are averaged over the bins by an exponential moving
  average of time constant ``coordination_tau_s`` (the lateral acceleration of gusts, which the
  aircraft weathervanes into without slipping, averages out over a few seconds; a slip stays),
  and a filter step is coordinated when both averages are below ``max_lateral_imbalance_mps2``
  and have been so for ``settle_s``.
* **Gating**: each measurement is fused only when its normalised innovation is within
  ``gate_sigma``; after ``gate_timeout_s`` of continuous rejection it is fused anyway (a
  filter that has lost the truth must be able to return).
* **Coasting**: a step at which the sideslip (or the airspeed) has not been fused for more
  than ``coast_s`` is *coasting*: the wind across the track is then the filter's prediction,
  its covariance grows at the stated rate, and the caller flags the span (``WIND_COASTING``)
  rather than trusting it.

Rate and cost
-------------
The filter runs at ``rate_hz`` (5 Hz by default) on bins of ``1 / rate_hz`` s on the absolute
time axis (``floor(t * rate_hz)``): each bin's measurement is the mean of its valid samples
(ground velocity, TAS, body y axis), computed vectorised. The recursion over bins is written with
Python floats (three states, six covariance terms, scalar updates: no NumPy call per step);
the RTS gains are computed vectorised and only the backward recursion is a scalar loop.

Causal and smoothed
-------------------
The causal estimate of a sample is the filter's state after the last bin that ends before the
sample's own bin starts (live can produce it as soon as the sample arrives;
:class:`OnlineWindFilter` does, with the same numbers). The smoothed estimate (replay) of a
sample is the Rauch-Tung-Striebel smoothed state of its own bin, from the same forward pass.
"""

from __future__ import annotations

import enum
import math
from array import array
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavframes.frames.airdata import MIN_AIRSPEED_MPS
from mavframes.frames.atmosphere import G0

F64 = NDArray[np.float64]

#: Time constant [s] of the airspeed average that gives the cruise airspeed.
TAS_TAU_S = 10.0


class WindEstimateMode(enum.IntEnum):
    """``mode`` of a row of the wind estimate (int8 codes; the export: its name, lower case)."""

    NONE = 0  # before the first valid bin: everything NaN
    FILTER = 1  # causal filter, both measurements fused recently
    SMOOTHED = 2  # RTS smoothed, both measurements fused recently
    COASTING = 3  # a measurement not fused for more than coast_s (filter or smoother)


#: The mode names by code, as the export writes them: ``none``, ``filter``, ``smoothed``,
#: ``coasting``.
WIND_ESTIMATE_MODES: tuple[str, ...] = tuple(m.name.lower() for m in WindEstimateMode)


@dataclass(frozen=True)
class WindFilterConfig:
    """Settings of the wind filter (SI: m/s, s, rad unless a name says otherwise)."""

    rate_hz: float = 2.0
    wind_walk_mps_per_sqrt_s: float = 0.2
    scale_walk_per_sqrt_s: float = 2e-5
    # noise densities of the two equations: a bin of dt seconds has sigma = density / sqrt(dt),
    # so the information per second does not depend on rate_hz (0.5 m/s and 0.03 rad at 5 Hz)
    airspeed_noise_mps_sqrt_s: float = 0.22
    sideslip_noise_rad_sqrt_s: float = 0.0134
    initial_wind_sigma_mps: float = 4.0
    initial_scale: float = 1.0
    initial_scale_sigma: float = 0.05
    gate_sigma: float = 4.0  # airspeed magnitude
    gate_timeout_s: float = 10.0
    sideslip_gate_sigma: float = 3.0
    sideslip_gate_timeout_s: float = 60.0
    max_lateral_imbalance_mps2: float = 0.3  # of the moving average
    max_lateral_imbalance_bin_mps2: float = 0.6  # of one bin's mean
    max_roll_rate_rad_s: float = math.radians(3.0)  # of one bin's mean |p|
    # the imbalance limits may grow by this fraction of the bank's own lateral acceleration
    # g |tan(phi)|: a steady-heading slip has an imbalance of about all of it (bank without
    # turn), while some aircraft (ArduPilot SITL's plane model) turn with a quarter of it to
    # spare at zero sideslip (0: off; such turns then count as uncoordinated and coast)
    max_imbalance_bank_fraction: float = 0.0
    coordination_tau_s: float = 3.0
    settle_s: float = 1.0
    coast_s: float = 3.0
    min_airspeed_mps: float = MIN_AIRSPEED_MPS
    # the aircraft counts as flying once samples have been valid (airspeed above
    # min_airspeed_mps) for airborne_confirm_s; then only bins whose airspeed is at least
    # min_airspeed_fraction of the cruise airspeed (the highest 10-s moving average, from 0, so
    # far) are fused:
    # the take-off and landing rolls, where the wheels hold a sideslip and the pitot lags, are not
    airborne_confirm_s: float = 10.0
    min_airspeed_fraction: float = 0.65

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")
        for name in (
            "airspeed_noise_mps_sqrt_s",
            "sideslip_noise_rad_sqrt_s",
            "initial_wind_sigma_mps",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")


@dataclass(frozen=True)
class WindFilterEstimate:
    """Per-sample output of the filter or the smoother (N rows, one per input sample).

    Also the wind estimate of :class:`mavframes.tables.Derived` (:func:`no_estimate` where it
    did not run).

    Attributes
    ----------
    wind_ned : (N, 3) float
        Wind, NED, toward [m/s]; ``[:, 2]`` is 0 (not estimated). NaN before the first bin.
    wind_sigma_ned : (N, 3) float
        1-sigma uncertainty per axis [m/s] from the covariance; ``[:, 2]`` NaN (not estimated).
    airspeed_scale, airspeed_scale_sigma : (N,) float
        ``k`` (``V_a,true = k TAS``) and its 1-sigma uncertainty.
    residual_mps : (N,) float
        ``|v_ground_ned - w| - k TAS`` of the sample at the estimate [m/s].
    coordinated : (N,) bool
        The filter step whose state the row carries was judged coordinated (the sideslip was
        fusable there).
    mode : (N,) int8
        A :class:`WindEstimateMode` code.
    """

    wind_ned: F64
    wind_sigma_ned: F64
    airspeed_scale: F64
    airspeed_scale_sigma: F64
    residual_mps: F64
    coordinated: NDArray[np.bool_]
    mode: NDArray[np.int8]

    def __len__(self) -> int:
        return int(self.mode.shape[0])

    @property
    def coasting(self) -> NDArray[np.bool_]:
        return self.mode == WindEstimateMode.COASTING


@dataclass(frozen=True)
class _Bins:
    """Per-bin means (B bins with at least one sample) and each sample's bin (lists for speed)."""

    index: NDArray[np.int64]  # (B,) absolute bin number floor(t * rate)
    valid: list  # (B,) bool: at least one valid sample
    vn: list
    ve: list
    vd: list
    tas: list
    yn: list
    ye: list
    yd: list
    xn: list  # horizontal body x axis (the heading approximation at start-up)
    xe: list
    imbalance: list  # (B,) mean lateral imbalance [m/s^2] (0 where unknown)
    lateral_accel: list  # (B,) mean lateral specific force [m/s^2] (0 where unknown)
    roll_rate: list  # (B,) mean |p| [rad/s] (0 where unknown)
    bank_accel: list  # (B,) mean g |tan(phi)| [m/s^2], the lateral acceleration of the bank


def lateral_imbalance_mps2(
    roll: ArrayLike, pitch: ArrayLike, omega_body: ArrayLike, tas_mps: ArrayLike
) -> F64:
    """Lateral acceleration the bank does not explain, ``TAS psi_dot - g tan(phi)`` [m/s^2].

    0 in a coordinated turn or straight flight wings level; about ``-g tan(phi)`` in a
    steady-heading slip (bank without turn); non-zero in a skidding or slipping turn. ``psi_dot
    = (q sin phi + r cos phi) / cos theta`` from the body rates ``omega_body = (p, q, r)``
    [rad/s]. Shapes ``(N,)``, ``(N,)``, ``(N, 3)``, ``(N,)``.
    """
    phi, theta = np.asarray(roll, np.float64), np.asarray(pitch, np.float64)
    w = np.asarray(omega_body, np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        psi_dot = (w[:, 1] * np.sin(phi) + w[:, 2] * np.cos(phi)) / np.cos(theta)
        return np.asarray(tas_mps, np.float64) * psi_dot - G0 * np.tan(phi)


def _bin_means(
    t_s: F64,
    v_ground_ned: F64,
    tas_mps: F64,
    R_body_from_ned: F64,
    imbalance_mps2: F64,
    lateral_accel_mps2: F64,
    roll_rate_rad_s: F64,
    cfg: WindFilterConfig,
) -> tuple[_Bins, NDArray[np.int64]]:
    """Bin the samples (sorted by time) and average the valid ones; also each sample's bin."""
    b_abs = np.floor(t_s * cfg.rate_hz).astype(np.int64)
    n = len(t_s)
    if n == 0:
        e: list = []
        return _Bins(np.zeros(0, np.int64), *([e] * 13)), np.zeros(0, np.int64)
    starts = np.concatenate([[0], np.flatnonzero(np.diff(b_abs)) + 1])
    sample_bin = np.cumsum(np.concatenate([[0], (np.diff(b_abs) != 0).astype(np.int64)]))
    y_ned = R_body_from_ned[:, 1, :]
    x_ned = R_body_from_ned[:, 0, :]
    cols = np.column_stack([v_ground_ned, tas_mps, y_ned, x_ned[:, :2]])
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(cols).all(axis=1) & (tas_mps >= cfg.min_airspeed_mps)
    w = valid.astype(np.float64)
    cols = np.where(valid[:, None], cols, 0.0)
    cnt = np.add.reduceat(w, starts)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.add.reduceat(cols, starts, axis=0) / cnt[:, None]
        imb = np.where(valid & np.isfinite(imbalance_mps2), imbalance_mps2, 0.0)
        imb_mean = np.nan_to_num(np.add.reduceat(imb, starts) / cnt)
        fy = np.where(valid & np.isfinite(lateral_accel_mps2), lateral_accel_mps2, 0.0)
        fy_mean = np.nan_to_num(np.add.reduceat(fy, starts) / cnt)
        p = np.where(valid & np.isfinite(roll_rate_rad_s), np.abs(roll_rate_rad_s), 0.0)
        p_mean = np.nan_to_num(np.add.reduceat(p, starts) / cnt)
        bank = G0 * np.abs(R_body_from_ned[:, 1, 2] / R_body_from_ned[:, 2, 2])
        bank = np.where(valid & np.isfinite(bank), bank, 0.0)
        bank_mean = np.nan_to_num(np.add.reduceat(bank, starts) / cnt)
    m = means.T.tolist()
    bins = _Bins(
        b_abs[starts],
        (cnt > 0).tolist(),
        m[0],
        m[1],
        m[2],
        m[3],
        m[4],
        m[5],
        m[6],
        m[7],
        m[8],
        imb_mean.tolist(),
        fy_mean.tolist(),
        p_mean.tolist(),
        bank_mean.tolist(),
    )
    return bins, sample_bin


class _FilterState:
    """The filter's state between bins (Python floats), and the per-bin history it records."""

    __slots__ = (
        "started",
        "t",
        "x",
        "P",
        "t_tas_ok",
        "t_beta_ok",
        "t_uncoord",
        "imb_ema",
        "fy_ema",
        "bank_ema",
        "tas_ema",
        "cruise",
        "t_airborne",
        "t_tas_try",
        "t_beta_try",
    )

    def __init__(self) -> None:
        self.started = False
        self.t = 0.0
        self.x = [math.nan, math.nan, math.nan]
        self.P = [math.nan] * 6  # p00 p01 p02 p11 p12 p22
        self.t_tas_ok = -math.inf
        self.t_beta_ok = -math.inf
        self.t_uncoord = -math.inf
        self.imb_ema = 0.0
        self.fy_ema = 0.0
        self.bank_ema = 0.0
        self.tas_ema = 0.0
        self.cruise = 0.0
        self.t_airborne = math.inf  # start of the current run of valid bins
        self.t_tas_try = math.inf  # start of the current run of rejections
        self.t_beta_try = math.inf


class _History:
    """Forward pass per bin: posterior x (B, 3), P (B, 6), predicted P (B, 6), flags (B,).

    Flags: bit 0 coasting, bit 1 coordinated.
    """

    def __init__(self) -> None:
        self.x, self.P, self.P_pred = array("d"), array("d"), array("d")
        self.flags = array("b")

    def arrays(self) -> tuple[F64, F64, F64, NDArray[np.int8]]:
        """The history as NumPy arrays (views of the buffers)."""
        return (
            np.frombuffer(self.x, np.float64).reshape(-1, 3),
            np.frombuffer(self.P, np.float64).reshape(-1, 6),
            np.frombuffer(self.P_pred, np.float64).reshape(-1, 6),
            np.frombuffer(self.flags, np.int8),
        )


def _run(bins: _Bins, st: _FilterState, cfg: WindFilterConfig, hist: _History) -> None:
    """Run the filter over the bins, continuing from ``st``; append every bin to ``hist``."""
    dt_bin = 1.0 / cfg.rate_hz
    qw2 = cfg.wind_walk_mps_per_sqrt_s**2
    qk2 = cfg.scale_walk_per_sqrt_s**2
    r_tas = cfg.airspeed_noise_mps_sqrt_s**2 / dt_bin
    r_beta = cfg.sideslip_noise_rad_sqrt_s**2 / dt_bin
    gate2, gate2_beta = cfg.gate_sigma**2, cfg.sideslip_gate_sigma**2
    timeout, timeout_beta = cfg.gate_timeout_s, cfg.sideslip_gate_timeout_s
    settle, coast = cfg.settle_s, cfg.coast_s
    started, t_prev = st.started, st.t
    wn, we, k = st.x
    p00, p01, p02, p11, p12, p22 = st.P
    t_tas_ok, t_beta_ok, t_uncoord = st.t_tas_ok, st.t_beta_ok, st.t_uncoord
    imb_ema, fy_ema, bank_ema = st.imb_ema, st.fy_ema, st.bank_ema
    tas_ema, cruise, t_airborne = st.tas_ema, st.cruise, st.t_airborne
    a_tas = min(1.0, dt_bin / TAS_TAU_S)
    frac, confirm = cfg.min_airspeed_fraction, cfg.airborne_confirm_s
    lim, lim_bin = cfg.max_lateral_imbalance_mps2, cfg.max_lateral_imbalance_bin_mps2
    lim_p = cfg.max_roll_rate_rad_s
    frac_bank = cfg.max_imbalance_bank_fraction
    tau = cfg.coordination_tau_s
    t_tas_try, t_beta_try = st.t_tas_try, st.t_beta_try
    sqrt = math.sqrt
    hx, hP, hPp, hc = hist.x.extend, hist.P.extend, hist.P_pred.extend, hist.flags.append
    for i, b in enumerate(bins.index.tolist()):
        t = (b + 0.5) * dt_bin
        valid = bins.valid[i]
        # flying: valid for airborne_confirm_s, and not far below the cruise airspeed seen
        if valid:
            tas = bins.tas[i]
            tas_ema += a_tas * (tas - tas_ema)  # from 0: a spike moves it little
            if tas_ema > cruise:
                cruise = tas_ema
            if t_airborne == math.inf:
                t_airborne = t
            valid = t - t_airborne >= confirm and tas >= frac * cruise
        else:
            t_airborne = math.inf
        if started:
            dt = t - t_prev
            p00 += qw2 * dt
            p11 += qw2 * dt
            p22 += qk2 * dt
        elif valid:
            # start-up: the heading approximation with the prior scale, a wide covariance
            k = cfg.initial_scale
            xn, xe = bins.xn[i], bins.xe[i]
            xh = sqrt(xn * xn + xe * xe) or 1.0
            wn = bins.vn[i] - k * bins.tas[i] * xn / xh
            we = bins.ve[i] - k * bins.tas[i] * xe / xh
            s0 = cfg.initial_wind_sigma_mps**2
            p00, p01, p02, p11, p12, p22 = s0, 0.0, 0.0, s0, 0.0, cfg.initial_scale_sigma**2
            started = True
            t_tas_ok = t_beta_ok = t
        hPp((p00, p01, p02, p11, p12, p22))
        if started:
            t_prev = t
        coordinated = False
        if valid and started:
            vn, ve, vd, tas = bins.vn[i], bins.ve[i], bins.vd[i], bins.tas[i]
            a = min(1.0, dt_bin / tau) if tau > 0 else 1.0
            imb_ema += a * (bins.imbalance[i] - imb_ema)
            fy_ema += a * (bins.lateral_accel[i] - fy_ema)
            imb, fy = bins.imbalance[i], bins.lateral_accel[i]
            bank_ema += a * (bins.bank_accel[i] - bank_ema)
            if (
                abs(imb_ema) > lim + frac_bank * bank_ema
                or abs(fy_ema) > lim
                or abs(imb) > lim_bin + frac_bank * bins.bank_accel[i]
                or abs(fy) > lim_bin
                or bins.roll_rate[i] > lim_p
            ):
                t_uncoord = t
            coordinated = t - t_uncoord >= settle
            # -- airspeed magnitude: h = |v - w| - k tas = 0
            an, ae = vn - wn, ve - we
            A = sqrt(an * an + ae * ae + vd * vd)
            if A > 0.0:
                h0, h1, h2 = -an / A, -ae / A, -tas
                y = k * tas - A
                q0 = p00 * h0 + p01 * h1 + p02 * h2
                q1 = p01 * h0 + p11 * h1 + p12 * h2
                q2 = p02 * h0 + p12 * h1 + p22 * h2
                S = h0 * q0 + h1 * q1 + h2 * q2 + r_tas
                if y * y <= gate2 * S or t - t_tas_try > timeout:
                    g = y / S
                    wn += q0 * g
                    we += q1 * g
                    p00 -= q0 * q0 / S
                    p01 -= q0 * q1 / S
                    p02 -= q0 * q2 / S
                    p11 -= q1 * q1 / S
                    p12 -= q1 * q2 / S
                    k += q2 * g
                    p22 -= q2 * q2 / S
                    t_tas_ok, t_tas_try = t, math.inf
                elif t_tas_try == math.inf:
                    t_tas_try = t
            # -- synthetic sideslip: h = y_b . (v - w) / |v - w| = 0, when coordinated
            if coordinated:
                yn, ye, yd = bins.yn[i], bins.ye[i], bins.yd[i]
                an, ae = vn - wn, ve - we
                A = sqrt(an * an + ae * ae + vd * vd)
                if A > 0.0:
                    beta = (yn * an + ye * ae + yd * vd) / A
                    h0 = -(yn - beta * an / A) / A
                    h1 = -(ye - beta * ae / A) / A
                    q0 = p00 * h0 + p01 * h1
                    q1 = p01 * h0 + p11 * h1
                    q2 = p02 * h0 + p12 * h1
                    S = h0 * q0 + h1 * q1 + r_beta
                    y = -beta
                    if y * y <= gate2_beta * S or t - t_beta_try > timeout_beta:
                        g = y / S
                        wn += q0 * g
                        we += q1 * g
                        k += q2 * g
                        p00 -= q0 * q0 / S
                        p01 -= q0 * q1 / S
                        p02 -= q0 * q2 / S
                        p11 -= q1 * q1 / S
                        p12 -= q1 * q2 / S
                        p22 -= q2 * q2 / S
                        t_beta_ok, t_beta_try = t, math.inf
                    elif t_beta_try == math.inf:
                        t_beta_try = t
        hx((wn, we, k))
        hP((p00, p01, p02, p11, p12, p22))
        coasting = started and (t - t_beta_ok > coast or t - t_tas_ok > coast)
        hc(coasting | (coordinated << 1))
    st.started, st.t = started, t_prev
    st.x = [wn, we, k]
    st.P = [p00, p01, p02, p11, p12, p22]
    st.t_tas_ok, st.t_beta_ok, st.t_uncoord = t_tas_ok, t_beta_ok, t_uncoord
    st.imb_ema, st.fy_ema, st.bank_ema = imb_ema, fy_ema, bank_ema
    st.tas_ema, st.cruise, st.t_airborne = tas_ema, cruise, t_airborne
    st.t_tas_try, st.t_beta_try = t_tas_try, t_beta_try


def _sym(P6: F64) -> F64:
    """(B, 6) upper-triangle terms -> (B, 3, 3) symmetric matrices."""
    p00, p01, p02, p11, p12, p22 = P6.T
    return np.stack(
        [
            np.stack([p00, p01, p02], -1),
            np.stack([p01, p11, p12], -1),
            np.stack([p02, p12, p22], -1),
        ],
        axis=-2,
    )


def _smooth(x_f: F64, P_f: F64, P_pred: F64) -> tuple[F64, F64]:
    """Rauch-Tung-Striebel backward pass of a random-walk model (``F = I``).

    ``x_f`` (B, 3), ``P_f`` (B, 6) posterior; ``P_pred`` (B, 6) prior of each bin (so the
    prediction of bin ``b + 1`` is ``x_f[b]``). Returns the smoothed x (B, 3), P (B, 6).
    """
    B = len(x_f)
    if B < 2:
        return x_f.copy(), P_f.copy()
    ok = np.isfinite(P_pred[1:]).all(axis=1) & np.isfinite(P_f[:-1]).all(axis=1)
    Pp = _sym(np.where(ok[:, None], P_pred[1:], [1.0, 0, 0, 1.0, 0, 1.0]))
    Pf = _sym(np.where(ok[:, None], P_f[:-1], 0.0))
    # gain C_b = P_f[b] P_pred[b+1]^-1; both symmetric, so C^T = solve(P_pred[b+1], P_f[b])
    C = np.swapaxes(np.linalg.solve(Pp, Pf), -1, -2).reshape(B - 1, 9).tolist()
    xf, Pfl, Ppl = x_f.tolist(), P_f.tolist(), P_pred.tolist()
    xs = array("d", bytes(8 * 3 * B))
    Ps = array("d", bytes(8 * 6 * B))
    xs[-3:] = array("d", xf[-1])
    Ps[-6:] = array("d", Pfl[-1])
    s0, s1, s2 = xf[-1]
    a00, a01, a02, a11, a12, a22 = Pfl[-1]
    for b in range(B - 2, -1, -1):
        c00, c01, c02, c10, c11, c12, c20, c21, c22 = C[b]
        f0, f1, f2 = xf[b]
        d0, d1, d2 = s0 - f0, s1 - f1, s2 - f2
        s0 = f0 + c00 * d0 + c01 * d1 + c02 * d2
        s1 = f1 + c10 * d0 + c11 * d1 + c12 * d2
        s2 = f2 + c20 * d0 + c21 * d1 + c22 * d2
        xs[3 * b], xs[3 * b + 1], xs[3 * b + 2] = s0, s1, s2
        e00, e01, e02, e11, e12, e22 = Ppl[b + 1]
        e00, e01, e02 = a00 - e00, a01 - e01, a02 - e02
        e11, e12, e22 = a11 - e11, a12 - e12, a22 - e22
        # M = C E (E symmetric), then C E C^T (symmetric: six terms)
        m00 = c00 * e00 + c01 * e01 + c02 * e02
        m01 = c00 * e01 + c01 * e11 + c02 * e12
        m02 = c00 * e02 + c01 * e12 + c02 * e22
        m10 = c10 * e00 + c11 * e01 + c12 * e02
        m11 = c10 * e01 + c11 * e11 + c12 * e12
        m12 = c10 * e02 + c11 * e12 + c12 * e22
        m20 = c20 * e00 + c21 * e01 + c22 * e02
        m21 = c20 * e01 + c21 * e11 + c22 * e12
        m22 = c20 * e02 + c21 * e12 + c22 * e22
        g00, g01, g02, g11, g12, g22 = Pfl[b]
        a00 = g00 + m00 * c00 + m01 * c01 + m02 * c02
        a01 = g01 + m00 * c10 + m01 * c11 + m02 * c12
        a02 = g02 + m00 * c20 + m01 * c21 + m02 * c22
        a11 = g11 + m10 * c10 + m11 * c11 + m12 * c12
        a12 = g12 + m10 * c20 + m11 * c21 + m12 * c22
        a22 = g22 + m20 * c20 + m21 * c21 + m22 * c22
        j = 6 * b
        Ps[j], Ps[j + 1], Ps[j + 2], Ps[j + 3], Ps[j + 4], Ps[j + 5] = a00, a01, a02, a11, a12, a22
    return np.frombuffer(xs).reshape(B, 3), np.frombuffer(Ps).reshape(B, 6)


def _per_sample(
    x_b: F64,
    P_b: F64,
    coast_b: NDArray[np.bool_],
    coord_b: NDArray[np.bool_],
    take: NDArray[np.int64],
    v_ground_ned: F64,
    tas_mps: F64,
    mode_ok: int,
) -> WindFilterEstimate:
    """Rows of the bins ``take`` (-1: none yet) for each sample."""
    n = len(take)
    have = take >= 0
    ti = np.maximum(take, 0)
    wind = np.full((n, 3), np.nan)
    sig = np.full((n, 3), np.nan)
    k = np.full(n, np.nan)
    sk = np.full(n, np.nan)
    mode = np.zeros(n, np.int8)
    coord = np.zeros(n, bool)
    if len(x_b):
        with np.errstate(invalid="ignore"):
            xs, Ps = x_b[ti], P_b[ti]
            started = have & np.isfinite(xs).all(axis=1)
            wind[started, :2] = xs[started, :2]
            wind[started, 2] = 0.0
            sig[started, 0] = np.sqrt(np.maximum(Ps[started, 0], 0.0))
            sig[started, 1] = np.sqrt(np.maximum(Ps[started, 3], 0.0))
            k[started] = xs[started, 2]
            sk[started] = np.sqrt(np.maximum(Ps[started, 5], 0.0))
            mode[started] = np.where(coast_b[ti][started], WindEstimateMode.COASTING, mode_ok)
            coord[started] = coord_b[ti][started]
    with np.errstate(invalid="ignore"):
        residual = np.linalg.norm(v_ground_ned - wind, axis=1) - k * tas_mps
    return WindFilterEstimate(wind, sig, k, sk, residual, coord, mode)


def _inputs(t_s, v_ground_ned, tas_mps, R_body_from_ned, imbalance, lateral_accel, roll_rate):
    t = np.asarray(t_s, np.float64).reshape(-1)
    n = t.shape[0]
    v = np.asarray(v_ground_ned, np.float64).reshape(n, 3)
    tas = np.asarray(tas_mps, np.float64).reshape(n)
    R = np.asarray(R_body_from_ned, np.float64).reshape(n, 3, 3)
    imb = np.broadcast_to(np.asarray(imbalance, np.float64), (n,))
    fy = np.zeros(n) if lateral_accel is None else np.asarray(lateral_accel, np.float64)
    fy = np.broadcast_to(fy, (n,))
    p = np.zeros(n) if roll_rate is None else np.asarray(roll_rate, np.float64)
    p = np.broadcast_to(p, (n,))
    if not np.all(np.isfinite(t)):
        raise ValueError("t_s must be finite")
    return t, v, tas, R, imb, fy, p


def filter_wind(
    t_s: ArrayLike,
    v_ground_ned: ArrayLike,
    tas_mps: ArrayLike,
    R_body_from_ned: ArrayLike,
    lateral_imbalance: ArrayLike = 0.0,
    lateral_accel_mps2: ArrayLike | None = None,
    roll_rate_rad_s: ArrayLike | None = None,
    *,
    smooth: bool = False,
    config: WindFilterConfig | None = None,
) -> WindFilterEstimate:
    """Wind and airspeed scale at every sample: the causal filter, or with ``smooth`` the RTS
    smoother (see the module docstring).

    Parameters
    ----------
    t_s : (N,) float
        Sample times [s], finite and non-decreasing (split a log at reboots first).
    v_ground_ned : (N, 3) float
        Ground velocity, NED [m/s].
    tas_mps : (N,) float
        Measured true airspeed [m/s] (``k`` absorbs a scale error).
    R_body_from_ned : (N, 3, 3) float
        Attitude.
    lateral_imbalance : (N,) float
        :func:`lateral_imbalance_mps2` of the samples [m/s^2] (0: assumed coordinated).
    lateral_accel_mps2 : (N,) float, optional
        Lateral specific force from an IMU (body y) [m/s^2], where the log has it.
    roll_rate_rad_s : (N,) float, optional
        Body roll rate p [rad/s]: rolling into or out of a turn is where adverse yaw slips
        (no sideslip is fused while the bin's mean |p| exceeds ``max_roll_rate_rad_s``).
    smooth : bool
        RTS-smoothed (replay) instead of causal (live).
    config : WindFilterConfig, optional

    Returns
    -------
    WindFilterEstimate
        N rows.

    Raises
    ------
    ValueError
        Times that are not finite and non-decreasing, or shapes that do not match.
    """
    cfg = config or WindFilterConfig()
    t, v, tas, R, imb, fy, p = _inputs(
        t_s,
        v_ground_ned,
        tas_mps,
        R_body_from_ned,
        lateral_imbalance,
        lateral_accel_mps2,
        roll_rate_rad_s,
    )
    if np.any(np.diff(t) < 0):
        raise ValueError("t_s must be non-decreasing (split the log at clock jumps)")
    bins, sample_bin = _bin_means(t, v, tas, R, imb, fy, p, cfg)
    hist = _History()
    _run(bins, _FilterState(), cfg, hist)
    x_f, P_f, P_pred, flags = hist.arrays()
    coast, coord = (flags & 1) != 0, (flags & 2) != 0
    if smooth:
        x_s, P_s = _smooth(x_f, P_f, P_pred)
        return _per_sample(x_s, P_s, coast, coord, sample_bin, v, tas, WindEstimateMode.SMOOTHED)
    return _per_sample(x_f, P_f, coast, coord, sample_bin - 1, v, tas, WindEstimateMode.FILTER)


class OnlineWindFilter:
    """The causal estimate of :func:`filter_wind`, samples fed as they arrive (the live path).

    A bin is run through the filter when the first sample of a later bin arrives; each sample's
    estimate is the state after the last bin before its own, so it is known on arrival. Feeding
    a log's samples in any batches gives the numbers of ``filter_wind(..., smooth=False)`` on
    the whole log. A time earlier than the last one (a reboot) starts the filter over.
    """

    def __init__(self, config: WindFilterConfig | None = None) -> None:
        self.config = config or WindFilterConfig()
        self.reset()

    def reset(self) -> None:
        """Forget everything."""
        self._state = _FilterState()
        self._open: tuple | None = None  # samples of the last bin, not yet run
        self._t_last = -math.inf
        self._last = (np.full(3, np.nan), np.full(6, np.nan), np.int8(0))

    def update_many(
        self,
        t_s: ArrayLike,
        v_ground_ned: ArrayLike,
        tas_mps: ArrayLike,
        R_body_from_ned: ArrayLike,
        lateral_imbalance: ArrayLike = 0.0,
        lateral_accel_mps2: ArrayLike | None = None,
        roll_rate_rad_s: ArrayLike | None = None,
    ) -> WindFilterEstimate:
        """Add M samples in time order; their causal estimates (M rows). Arguments as
        :func:`filter_wind`'s."""
        cols = _inputs(
            t_s,
            v_ground_ned,
            tas_mps,
            R_body_from_ned,
            lateral_imbalance,
            lateral_accel_mps2,
            roll_rate_rad_s,
        )
        t = cols[0]
        m = len(t)
        back = np.flatnonzero(np.diff(np.concatenate([[self._t_last], t])) < 0)
        if len(back):  # a reboot: the part before it, then start over
            j = int(back[0])
            parts = []
            if j > 0:
                parts.append(self.update_many(*(c[:j] for c in cols)))
            self.reset()
            parts.append(self.update_many(*(c[j:] for c in cols)))
            return parts[0] if len(parts) == 1 else _concat(*parts)
        x_rows = np.empty((m, 3))
        P_rows = np.empty((m, 6))
        flag_rows = np.empty(m, np.int8)
        if m:
            self._t_last = float(t[-1])
            cfg = self.config
            n_open = 0 if self._open is None else len(self._open[0])
            allc = (
                cols
                if self._open is None
                else tuple(np.concatenate([o, c]) for o, c in zip(self._open, cols, strict=True))
            )
            b_all = np.floor(allc[0] * cfg.rate_hz).astype(np.int64)
            nc = int(np.searchsorted(b_all, b_all[-1], side="left"))  # samples of closed bins
            k_new = max(nc - n_open, 0)  # of this batch's samples, those in closed bins
            if nc:
                bins, sbin = _bin_means(*(c[:nc] for c in allc), cfg)
                hist = _History()
                _run(bins, self._state, cfg, hist)
                xb, Pb, _, cb = hist.arrays()  # cb: the flags
                # previous bin of each sample: in this run, or the last one of the run before
                prev = sbin[n_open:] - 1
                first = prev < 0
                lx, lP, lc = self._last
                x_rows[:k_new] = np.where(first[:, None], lx, xb[np.maximum(prev, 0)])
                P_rows[:k_new] = np.where(first[:, None], lP, Pb[np.maximum(prev, 0)])
                flag_rows[:k_new] = np.where(first, lc, cb[np.maximum(prev, 0)])
                self._last = (xb[-1], Pb[-1], cb[-1])
            lx, lP, lc = self._last
            x_rows[k_new:] = lx
            P_rows[k_new:] = lP
            flag_rows[k_new:] = lc
            self._open = tuple(c[nc:] for c in allc)
        return _per_sample(
            x_rows, P_rows, (flag_rows & 1) != 0, (flag_rows & 2) != 0, np.arange(m),
            cols[1], cols[2], WindEstimateMode.FILTER,
        )  # fmt: skip


def no_estimate(n: int) -> WindFilterEstimate:
    """The estimate of ``n`` rows where none ran: NaN, mode none."""
    nan3 = np.full((n, 3), np.nan)
    nan = np.full(n, np.nan)
    return WindFilterEstimate(
        nan3, nan3.copy(), nan, nan.copy(), nan.copy(), np.zeros(n, bool), np.zeros(n, np.int8)
    )  # fmt: skip


def _cut(a, i, j):
    return None if a is None else a[i:j]


def _concat(a: WindFilterEstimate, b: WindFilterEstimate) -> WindFilterEstimate:
    return WindFilterEstimate(
        *(np.concatenate([getattr(a, f), getattr(b, f)]) for f in a.__dataclass_fields__)
    )
