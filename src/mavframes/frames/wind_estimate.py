"""Wind estimated from ground velocity, attitude and airspeed when no wind message comes.

Model
-----
Over a sliding time window, a least-squares fit of a constant wind ``w`` (NED, toward) and an
airspeed scale factor ``k`` (``V_a,true = k * V_measured``, so a pitot's EAS / CAS or a
calibration error is absorbed) to

    v_ground_ned_i = w + k * V_measured_i * d_ned_i

where ``d_ned_i = R_body_from_ned_i^T @ (cos a cos b, sin b, sin a cos b)`` is the unit direction
of the air-relative velocity that the attitude implies, with an assumed angle of attack ``a``
and sideslip ``b`` (the body x axis when both are 0). The model is linear in ``(w, k)``, so the
windowed normal equations come from running sums and close in closed form
(``k = cov(a, v) / var(a)`` with ``a_i = V_i d_i``, ``w = mean(v) - k mean(a)``).

* Only the horizontal rows are fitted by default, and ``wind_ned[:, 2]`` is then 0 by
  assumption (as in :func:`mavframes.frames.wind_ned_from_heading_approx`): a vertical wind
  cannot be told from an error of the assumed angle of attack (in level flight
  ``v_d = w_d - V sin(theta - alpha)``, so a 1 deg error of alpha at 20 m/s is a 0.35 m/s
  vertical wind). ``fit_vertical=True`` fits ``w_d`` too and makes sense with a measured
  ``alpha`` per sample.
* Bias of the direction: the true air velocity is ``R^T V_a (cos a cos b, sin b, sin a cos b)``
  with the true a, b. Leaving ``a`` out (``alpha=0``) turns the horizontal air direction by
  about ``a sin(phi)`` in a bank phi (the nose points inside the turn): in a steady turn the
  error is a constant rotation of ``d``, which averages out of ``w`` over whole turns but biases
  ``w`` across the track on part of a turn, by up to about ``V_a a sin(phi)``. A fixed trim
  ``alpha`` removes most of it (what is left is the change of alpha with load factor); a
  measured sideslip does the same for ``b`` (coordinated flight: ``b ~ 0``). In a climb,
  ``a`` also tilts ``d`` vertically; its effect on the horizontal rows is second order
  (``cos(theta) / cos(theta - a)``) and ``k`` absorbs it.
* The fit needs the air-velocity direction to vary within the window (a turn): with a constant
  heading, ``k`` and the wind along the heading are one unknown. Below
  ``min_heading_spread_deg`` the estimate falls back to the window mean of
  :func:`mavframes.frames.wind_ned_from_heading_approx` with ``k = airspeed_scale_prior``,
  flagged :data:`MODE_HEADING_APPROX`. A fitted ``k`` outside ``airspeed_scale_bounds`` is taken
  as a failed fit and falls back the same way.
* A window that is not well posed after one that was (a straight leg after a turn) need not
  forget what the turn taught: the airspeed scale ``k`` changes slowly (a pitot's calibration,
  the EAS/TAS ratio), the wind may not. With ``hold_s > 0`` the ``k`` of the nearest
  well-posed fit no more than ``hold_s`` away (causal: the last one; centred: the nearest
  either side) is held, and the wind comes from the heading approximation scaled by it, which
  follows a changing wind: :data:`MODE_HELD_SCALE`. Only the sideslip is then assumed (zero).
* The window is in time: causal ``(t - window_s, t]`` (usable live; :class:`OnlineWindEstimator`
  gives the same numbers one sample at a time) or centred ``[t - window_s/2, t + window_s/2]``
  (replay). For a wind that changes linearly in time the causal estimate is the wind at the
  window's mean sample time, so it lags by about ``window_s / 2``; the centred one does not.
  Samples with a NaN input (yaw too, so a gimbal-locked attitude), or an airspeed below
  ``min_airspeed``, are left out of the sums; a window with fewer than ``min_samples``
  samples gives NaN, :data:`MODE_NONE`.

Quality figures per sample: the heading spread of the air-velocity direction in the window
(the width [deg] of the evenly filled arc of headings that has the same mean resultant length:
0 for a constant heading, 360 for headings evenly around the circle, about 300 for one and a
half turns), the RMS of the fit residual ``|v_g - w - k V d|`` [m/s] (horizontal, or 3D with
``fit_vertical``), the number of samples and the fitted ``k``.

Measured on the test flights (60 s causal window, horizontal wind known by construction, 0.2
m/s of noise on the kinematic one): after one full turn at 30 deg of bank the RMS error is
0.08 m/s (kinematic, 20 m/s, alpha 4-4.6 deg) and 0.24 m/s (JSBSim c172x, 40 m/s, alpha
2.5-4 deg) with ``alpha=0``, 0.03 and 0.07 m/s with a fixed ``alpha`` of 3 deg; part-turn
windows just past the 180 deg threshold reach 0.7 m/s on JSBSim with ``alpha=0`` (0.17 with 3
deg). A wind veering 10 deg/min is followed with a lag of 30 s (``window_s / 2``) causally and
none centred.

Everything is vectorised over samples (cumulative sums; no Python loop over samples) except the
online form, which is O(1) per sample.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavframes.frames.aero_frames import rot_body_from_wind
from mavframes.frames.airdata import MIN_AIRSPEED_MPS, body_to_ned
from mavframes.frames.rotations import euler_from_rot_body_from_ned, rot_body_from_ned
from mavframes.frames.wind import wind_ned_from_heading_approx

#: ``mode`` codes (int8) of a :class:`WindEstimate` and their names.
MODE_NONE = 0  # too few valid samples in the window: everything NaN
MODE_FIT = 1  # least-squares fit of wind and airspeed scale
MODE_HEADING_APPROX = 2  # heading spread too small (or k out of bounds): heading approximation
MODE_HELD_SCALE = 3  # not well posed, k held from a fit within hold_s: scaled heading approx.
#: Codes 4-6 are the recursive filter's (:mod:`mavframes.frames.wind_filter`).
WIND_ESTIMATE_MODES: tuple[str, ...] = (
    "none",
    "fit",
    "heading_approx",
    "held_scale",
    "filter",
    "smoothed",
    "coasting",
)

# Columns of the per-sample statistics whose window sums make the normal equations.
_N, _AN, _AE, _AD, _AAH, _AAD, _VN, _VE, _VD, _AVH, _AVD, _VVH, _VVD = range(13)
# b: the horizontal air velocity along the heading for k = 1 (the heading approximation's).
_COS, _SIN, _BN, _BE, _VB, _BB = range(13, 19)
_K = 19

# Inverse of sinc on [0, pi], tabulated against sqrt(1 - sinc(x)), which is close to linear
# in x (x ~ sqrt(6) u near 0), so linear interpolation is accurate to well under 0.1 deg.
_X_TABLE = np.linspace(0.0, np.pi, 4097)
_U_TABLE = np.sqrt(1.0 - np.sinc(_X_TABLE / np.pi))


@dataclass(frozen=True)
class WindEstimate:
    """Wind estimates of N samples (one per input sample).

    Attributes
    ----------
    wind_ned : (N, 3) float
        Wind, NED, toward [m/s]; ``[:, 2]`` is 0 unless fitted. NaN where ``mode`` is none.
    airspeed_scale : (N,) float
        ``k`` with ``V_a,true = k V_measured``: fitted (fit), the prior (heading_approx), NaN
        (none).
    heading_spread_deg : (N,) float
        Spread of the air-velocity heading in the window, 0..360 deg; NaN without samples.
    residual_mps : (N,) float
        RMS over the window of the residual vector ``|v_g - w - k V d|`` of the model in use
        [m/s]: horizontal, or 3D with ``fit_vertical``.
    n_samples : (N,) int64
        Valid samples in the window.
    mode : (N,) int8
        :data:`MODE_NONE`, :data:`MODE_FIT` or :data:`MODE_HEADING_APPROX`.
    """

    wind_ned: NDArray[np.float64]
    airspeed_scale: NDArray[np.float64]
    heading_spread_deg: NDArray[np.float64]
    residual_mps: NDArray[np.float64]
    n_samples: NDArray[np.int64]
    mode: NDArray[np.int8]

    def __len__(self) -> int:
        return int(self.mode.shape[0])


def _f(x: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(x, dtype=np.float64)


def _attitude(
    R_body_from_ned: ArrayLike | None,
    roll: ArrayLike | None,
    pitch: ArrayLike | None,
    yaw: ArrayLike | None,
) -> NDArray[np.float64]:
    if R_body_from_ned is not None:
        if roll is not None or pitch is not None or yaw is not None:
            raise ValueError("give the attitude either as R_body_from_ned or as roll/pitch/yaw")
        return _f(R_body_from_ned)
    if roll is None or pitch is None or yaw is None:
        raise ValueError("the attitude is missing: give R_body_from_ned or all of roll/pitch/yaw")
    return rot_body_from_ned(roll, pitch, yaw)


def _air_direction_body(alpha: ArrayLike, beta: ArrayLike) -> NDArray[np.float64]:
    """Unit air-velocity direction in body axes, ``(cos a cos b, sin b, sin a cos b)``."""
    return rot_body_from_wind(alpha, beta)[..., :, 0]


def _sample_stats(
    v_ground_ned: NDArray[np.float64],
    airspeed_mps: NDArray[np.float64],
    R_body_from_ned: NDArray[np.float64],
    d_body: NDArray[np.float64],
    airspeed_scale_prior: float,
    min_airspeed: float,
) -> NDArray[np.float64]:
    """Per-sample terms ``(N, _K)`` of the window sums; rows of invalid samples are 0."""
    n = v_ground_ned.shape[0]
    d_ned = body_to_ned(R_body_from_ned, np.broadcast_to(d_body, (n, 3)))
    a = airspeed_mps[:, None] * d_ned
    v = v_ground_ned
    _, _, psi = euler_from_rot_body_from_ned(R_body_from_ned)
    w_h = wind_ned_from_heading_approx(v, psi, airspeed_scale_prior * airspeed_mps)
    chi_d = np.arctan2(d_ned[:, 1], d_ned[:, 0])
    s = np.empty((n, _K), order="F")  # column writes and the cumsum run contiguous
    s[:, _N] = 1.0
    s[:, _AN : _AD + 1] = a
    s[:, _AAH] = a[:, 0] ** 2 + a[:, 1] ** 2
    s[:, _AAD] = a[:, 2] ** 2
    s[:, _VN : _VD + 1] = v
    s[:, _AVH] = a[:, 0] * v[:, 0] + a[:, 1] * v[:, 1]
    s[:, _AVD] = a[:, 2] * v[:, 2]
    s[:, _VVH] = v[:, 0] ** 2 + v[:, 1] ** 2
    s[:, _VVD] = v[:, 2] ** 2
    s[:, _COS] = np.cos(chi_d)
    s[:, _SIN] = np.sin(chi_d)
    # w_h = v - k0 b, so b = (v - w_h) / k0: the heading approximation's air velocity per unit k
    # (its sqrt(V^2 - v_d^2) is taken as linear in k, exact without vertical speed and within
    # 0.1 % at 2 m/s of climb).
    b = (v[:, :2] - w_h[:, :2]) / airspeed_scale_prior
    s[:, _BN] = b[:, 0]
    s[:, _BE] = b[:, 1]
    s[:, _VB] = v[:, 0] * b[:, 0] + v[:, 1] * b[:, 1]
    s[:, _BB] = b[:, 0] ** 2 + b[:, 1] ** 2
    with np.errstate(invalid="ignore"):
        valid = np.all(np.isfinite(s), axis=1) & (airspeed_mps >= min_airspeed)
    s[~valid] = 0.0
    return s


def heading_spread_deg(mean_resultant_length: ArrayLike) -> NDArray[np.float64]:
    """Width [deg, 0..360] of the evenly filled arc of headings with this mean resultant length.

    For headings spread evenly over an arc of width ``D`` the mean resultant length
    ``|mean(exp(i chi))|`` is ``sin(D/2) / (D/2)``; this inverts that relation (values are
    clipped to [0, 1]; NaN stays NaN).
    """
    r = np.clip(_f(mean_resultant_length), 0.0, 1.0)
    with np.errstate(invalid="ignore"):
        x = np.interp(np.sqrt(1.0 - r), _U_TABLE, _X_TABLE)
    return np.where(np.isfinite(r), np.rad2deg(2.0 * x), np.nan)


def _solve(
    sums: NDArray[np.float64],
    *,
    fit_vertical: bool,
    min_heading_spread_deg: float,
    min_samples: int,
    airspeed_scale_prior: float,
    airspeed_scale_bounds: tuple[float, float],
) -> WindEstimate:
    """Wind estimates of M windows from their sums ``(M, _K)``."""
    S = sums
    n = np.rint(S[:, _N]).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        nf = np.where(n > 0, S[:, _N], np.nan)
        c_aa = S[:, _AAH] - (S[:, _AN] ** 2 + S[:, _AE] ** 2) / nf
        c_av = S[:, _AVH] - (S[:, _AN] * S[:, _VN] + S[:, _AE] * S[:, _VE]) / nf
        c_vv = S[:, _VVH] - (S[:, _VN] ** 2 + S[:, _VE] ** 2) / nf
        if fit_vertical:
            c_aa = c_aa + S[:, _AAD] - S[:, _AD] ** 2 / nf
            c_av = c_av + S[:, _AVD] - S[:, _AD] * S[:, _VD] / nf
            c_vv = c_vv + S[:, _VVD] - S[:, _VD] ** 2 / nf
        k = c_av / c_aa
        w_fit = (S[:, _VN : _VD + 1] - k[:, None] * S[:, _AN : _AD + 1]) / nf[:, None]
        if not fit_vertical:
            w_fit[:, 2] = 0.0
        # Residual sum of squares at the solution, from the same sums (k = c_av / c_aa).
        ss_fit = c_vv - k * c_av
        res_fit = np.sqrt(np.maximum(ss_fit, 0.0) / nf)

        w_app, res_app = _scaled_approx(S, np.full(len(S), airspeed_scale_prior))

        spread = heading_spread_deg(np.hypot(S[:, _COS], S[:, _SIN]) / nf)
        enough = n >= max(int(min_samples), 1)
        k_lo, k_hi = airspeed_scale_bounds
        fit_ok = (
            enough & (spread >= min_heading_spread_deg) & (c_aa > 0) & (k >= k_lo) & (k <= k_hi)
        )
    mode = np.where(fit_ok, MODE_FIT, np.where(enough, MODE_HEADING_APPROX, MODE_NONE))
    mode = mode.astype(np.int8)
    wind = np.where(fit_ok[:, None], w_fit, np.where(enough[:, None], w_app, np.nan))
    scale = np.where(fit_ok, k, np.where(enough, airspeed_scale_prior, np.nan))
    residual = np.where(fit_ok, res_fit, np.where(enough, res_app, np.nan))
    return WindEstimate(
        wind_ned=wind,
        airspeed_scale=scale,
        heading_spread_deg=spread,
        residual_mps=residual,
        n_samples=n,
        mode=mode,
    )


def _scaled_approx(
    S: NDArray[np.float64], k: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Window mean of the heading approximation with airspeed scale ``k``, and its RMS residual.

    ``w = mean(v_h - k b)``; the residual is the RMS of ``|v_h - k b - w|`` over the window.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        nf = np.where(S[:, _N] > 0, S[:, _N], np.nan)
        wn = (S[:, _VN] - k * S[:, _BN]) / nf
        we = (S[:, _VE] - k * S[:, _BE]) / nf
        ss = S[:, _VVH] - 2 * k * S[:, _VB] + k * k * S[:, _BB] - nf * (wn * wn + we * we)
        res = np.sqrt(np.maximum(ss, 0.0) / nf)
    return np.stack([wn, we, np.zeros_like(wn)], axis=-1), res


def _hold(
    est: WindEstimate,
    sums: NDArray[np.float64],
    t: NDArray[np.float64],
    hold_s: float,
    centred: bool,
) -> WindEstimate:
    """Heading-approximation rows rescaled by the ``k`` of the nearest fit within ``hold_s``."""
    if hold_s <= 0:
        return est
    fit = est.mode == MODE_FIT
    if not fit.any():
        return est
    n = len(t)
    idx = np.arange(n)
    prev = np.maximum.accumulate(np.where(fit, idx, -1))
    nxt = np.minimum.accumulate(np.where(fit, idx, n)[::-1])[::-1]
    with np.errstate(invalid="ignore"):
        age_prev = np.where(prev >= 0, t - t[np.maximum(prev, 0)], np.inf)
        age_next = np.where(nxt < n, t[np.minimum(nxt, n - 1)] - t, np.inf) if centred else np.inf
    src = np.where(age_next < age_prev, nxt, prev)
    age = np.minimum(age_prev, age_next)
    take = (est.mode == MODE_HEADING_APPROX) & (age <= hold_s)
    if not take.any():
        return est
    wind, scale = est.wind_ned.copy(), est.airspeed_scale.copy()
    residual, mode = est.residual_mps.copy(), est.mode.copy()
    scale[take] = est.airspeed_scale[src[take]]
    wind[take], residual[take] = _scaled_approx(sums[take], scale[take])
    mode[take] = MODE_HELD_SCALE
    return WindEstimate(wind, scale, est.heading_spread_deg, residual, est.n_samples, mode)


def estimate_wind(
    t_s: ArrayLike,
    v_ground_ned: ArrayLike,
    airspeed_mps: ArrayLike,
    R_body_from_ned: ArrayLike | None = None,
    *,
    roll: ArrayLike | None = None,
    pitch: ArrayLike | None = None,
    yaw: ArrayLike | None = None,
    alpha: ArrayLike = 0.0,
    beta: ArrayLike = 0.0,
    window_s: float = 60.0,
    centred: bool = False,
    fit_vertical: bool = False,
    min_heading_spread_deg: float = 180.0,
    min_samples: int = 10,
    min_airspeed: float = MIN_AIRSPEED_MPS,
    airspeed_scale_prior: float = 1.0,
    airspeed_scale_bounds: tuple[float, float] = (0.5, 2.0),
    hold_s: float = 0.0,
) -> WindEstimate:
    """Sliding-window wind and airspeed-scale estimate at every sample (see the module doc).

    Parameters
    ----------
    t_s : (N,) float
        Sample times [s], finite and non-decreasing (split a log at clock jumps first).
    v_ground_ned : (N, 3) float
        Ground velocity, NED [m/s].
    airspeed_mps : (N,) float
        Measured airspeed magnitude [m/s] (TAS, or EAS / CAS: ``k`` absorbs the ratio).
    R_body_from_ned : (N, 3, 3) float, optional
        Attitude; or give ``roll``, ``pitch``, ``yaw`` [rad], (N,) each.
    alpha, beta : float or (N,) float
        Angle of attack and sideslip [rad] assumed for the direction of the air velocity in
        body axes (0: the body x axis). A trim alpha, or measured values.
    window_s : float
        Window length [s].
    centred : bool
        False: causal window ``(t - window_s, t]`` ending at the sample (ties in time after it
        are left out, as live). True: centred ``[t - window_s/2, t + window_s/2]``.
    fit_vertical : bool
        Also fit the vertical wind (else ``wind_ned[:, 2] = 0`` by assumption).
    min_heading_spread_deg : float
        Heading spread [deg] from which the fit is used.
    min_samples : int
        Fewer valid samples in a window give NaN, mode none.
    min_airspeed : float
        Samples with a lower measured airspeed [m/s] are left out (not flying, pitot noise).
    airspeed_scale_prior : float
        ``k`` of the heading-approximation fallback.
    airspeed_scale_bounds : (float, float)
        A fitted ``k`` outside these is rejected (fallback to the heading approximation).
    hold_s : float
        Where a window is not well posed, hold the airspeed scale of the nearest well-posed fit
        up to this far away [s] (0: never; the prior scale is used there).

    Returns
    -------
    WindEstimate
        N rows.

    Raises
    ------
    ValueError
        Shapes that do not match, a missing or doubly given attitude, or times that are not
        finite and non-decreasing.
    """
    t = _f(t_s)
    v = _f(v_ground_ned)
    va = _f(airspeed_mps)
    R = _attitude(R_body_from_ned, roll, pitch, yaw)
    n = t.shape[0]
    if t.ndim != 1 or v.shape != (n, 3) or va.shape != (n,) or R.shape != (n, 3, 3):
        raise ValueError(
            f"shapes do not match: t_s {t.shape}, v_ground_ned {v.shape} (N, 3), "
            f"airspeed_mps {va.shape} (N,), R_body_from_ned {R.shape} (N, 3, 3)"
        )
    for name, x in (("alpha", alpha), ("beta", beta)):
        if np.ndim(x) not in (0, 1) or (np.ndim(x) == 1 and np.shape(x) != (n,)):
            raise ValueError(f"{name} must be a float or an (N,) array, got shape {np.shape(x)}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ValueError("t_s must be finite and non-decreasing (split the log at clock jumps)")
    stats = _sample_stats(
        v, va, R, _air_direction_body(alpha, beta), airspeed_scale_prior, min_airspeed
    )
    cum = np.zeros((n + 1, _K), order="F")
    np.cumsum(stats, axis=0, out=cum[1:])
    del stats
    if centred:
        lo = np.searchsorted(t, t - 0.5 * window_s, side="left")
        hi = np.searchsorted(t, t + 0.5 * window_s, side="right")
    else:
        lo = np.searchsorted(t, t - window_s, side="right")
        hi = np.arange(1, n + 1)
    sums = cum[hi]
    sums -= cum[lo]
    del cum
    est = _solve(
        sums,
        fit_vertical=fit_vertical,
        min_heading_spread_deg=min_heading_spread_deg,
        min_samples=min_samples,
        airspeed_scale_prior=airspeed_scale_prior,
        airspeed_scale_bounds=airspeed_scale_bounds,
    )
    return _hold(est, sums, t, hold_s, centred)


class OnlineWindEstimator:
    """The causal estimate of :func:`estimate_wind`, one sample at a time (the live path).

    Keeps the per-sample sums of the window and a running total: O(1) per sample. Feeding the
    samples of a log in order gives the numbers of ``estimate_wind(..., centred=False)`` (to
    rounding). A time earlier than the last one (a reboot) empties the window first.
    Options are those of :func:`estimate_wind`.
    """

    #: The running total is recomputed from the window after this many removals, so rounding
    #: cannot build up over a long flight.
    RESYNC_EVERY = 4096

    def __init__(
        self,
        *,
        window_s: float = 60.0,
        fit_vertical: bool = False,
        min_heading_spread_deg: float = 180.0,
        min_samples: int = 10,
        min_airspeed: float = MIN_AIRSPEED_MPS,
        airspeed_scale_prior: float = 1.0,
        airspeed_scale_bounds: tuple[float, float] = (0.5, 2.0),
        hold_s: float = 0.0,
    ) -> None:
        self.window_s = float(window_s)
        self.hold_s = float(hold_s)
        self.min_airspeed = float(min_airspeed)
        self.airspeed_scale_prior = float(airspeed_scale_prior)
        self._solve_kw = dict(
            fit_vertical=fit_vertical,
            min_heading_spread_deg=min_heading_spread_deg,
            min_samples=min_samples,
            airspeed_scale_prior=airspeed_scale_prior,
            airspeed_scale_bounds=airspeed_scale_bounds,
        )
        self._d_key: tuple[float, float] | None = None
        self._d_body = np.empty(3)
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        self._window: deque[tuple[float, NDArray[np.float64]]] = deque()
        self._total = np.zeros(_K)
        self._removed = 0
        self._t_last = -np.inf
        self._last_fit: tuple[float, float] | None = None  # (time, airspeed scale) of a fit

    def update(
        self,
        t_s: float,
        v_ground_ned: ArrayLike,
        airspeed_mps: float,
        R_body_from_ned: ArrayLike,
        alpha: float = 0.0,
        beta: float = 0.0,
    ) -> WindEstimate:
        """Add one sample (``v_ground_ned`` (3,), ``R_body_from_ned`` (3, 3)); its estimate.

        Returns a :class:`WindEstimate` of one row. A non-finite ``t_s`` raises ValueError.
        """
        return self.update_many(
            [t_s],
            _f(v_ground_ned).reshape(1, 3),
            [airspeed_mps],
            _f(R_body_from_ned).reshape(1, 3, 3),
            alpha,
            beta,
        )

    def update_many(
        self,
        t_s: ArrayLike,
        v_ground_ned: ArrayLike,
        airspeed_mps: ArrayLike,
        R_body_from_ned: ArrayLike,
        alpha: float = 0.0,
        beta: float = 0.0,
    ) -> WindEstimate:
        """Add M samples in time order (``(M,)``, ``(M, 3)``, ``(M,)``, ``(M, 3, 3)``).

        The same numbers as M calls of :meth:`update`, with the per-sample terms and the solves
        vectorised over the M samples. A non-finite time raises ValueError.
        """
        t = _f(t_s).reshape(-1)
        if not np.all(np.isfinite(t)):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        key = (float(alpha), float(beta))
        if key != self._d_key:
            self._d_key, self._d_body = key, _air_direction_body(alpha, beta)
        stats = _sample_stats(
            _f(v_ground_ned).reshape(-1, 3),
            _f(airspeed_mps).reshape(-1),
            _f(R_body_from_ned).reshape(-1, 3, 3),
            self._d_body,
            self.airspeed_scale_prior,
            self.min_airspeed,
        )
        m = len(t)
        sums = np.empty((m, _K))
        for i in range(m):
            ti = float(t[i])
            if ti < self._t_last:
                self.reset()
            self._t_last = ti
            row = stats[i].copy()
            self._window.append((ti, row))
            self._total += row
            t_cut = ti - self.window_s
            while self._window[0][0] <= t_cut:
                self._total -= self._window.popleft()[1]
                self._removed += 1
            if self._removed >= self.RESYNC_EVERY:
                self._total = np.sum([r for _, r in self._window], axis=0)
                self._removed = 0
            sums[i] = self._total
        est = _solve(sums, **self._solve_kw)
        # The held scale: the k of the last fit up to hold_s before each sample, in order.
        held_k = np.full(m, np.nan)
        for i in range(m):
            if est.mode[i] == MODE_FIT:
                self._last_fit = (float(t[i]), float(est.airspeed_scale[i]))
            elif (
                est.mode[i] == MODE_HEADING_APPROX
                and self._last_fit is not None
                and t[i] - self._last_fit[0] <= self.hold_s
            ):
                held_k[i] = self._last_fit[1]
        take = np.isfinite(held_k)
        if take.any():
            wind, scale = est.wind_ned.copy(), est.airspeed_scale.copy()
            residual, mode = est.residual_mps.copy(), est.mode.copy()
            scale[take] = held_k[take]
            wind[take], residual[take] = _scaled_approx(sums[take], held_k[take])
            mode[take] = MODE_HELD_SCALE
            est = WindEstimate(wind, scale, est.heading_spread_deg, residual, est.n_samples, mode)
        return est
