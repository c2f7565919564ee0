"""Aligned inputs -> every chapter-2 quantity (:class:`~mavframes.tables.Derived`).

Calls only :mod:`mavframes.frames`; knows nothing of MAVLink or Rerun. Work is vectorised over
rows and split into chunks that run on a small thread pool (NumPy releases the GIL), so a long
log uses every core and the temporaries stay in cache.

Choices stated once:

* The attitude matrix comes from ATTITUDE_QUATERNION where that message is present (valid at
  pitch +-90 deg), else from ATTITUDE's Euler angles. At gimbal lock the roll and yaw columns
  are NaN (flag ``GIMBAL_LOCK``) and so is the crab angle, which needs a heading.
* The airspeed of the wind triangle is ``|V_g - V_w|`` (a true airspeed); the autopilot's own
  reported airspeed is shown beside it, and converted to TAS in ``extra["airspeed_tas"]``.
* A vehicle that does not fly gets no air data (flag ``NOT_AIRCRAFT``), but course, ground speed
  and the wind are still derived.
* The wind estimate runs whenever a flying vehicle reports an airspeed: it fills the rows
  without an autopilot wind (``wind_source`` auto) or every row (``estimate``), and always goes
  to ``extra`` for the cross-check. It is fed the reported airspeed converted to TAS, the
  attitude and the body rates, never the autopilot's own wind or AOA_SSA, so that it stays an
  independent witness. The default estimator is the recursive filter of
  :mod:`mavframes.frames.wind_filter` (replay smooths it, live filters causally; rows where it
  coasts are flagged ``WIND_COASTING``); ``estimator = "window"`` selects the sliding fit of
  :mod:`mavframes.frames.wind_estimate` (replay centres its window; live is causal).
* Estimate columns in ``extra`` (both estimators): ``wind_estimate_ned``, ``_mode``,
  ``_airspeed_scale``, ``_residual_mps`` (``|V_g - V_w| - k TAS``), ``_sigma_ned`` (1 sigma per
  axis, [m/s]; NaN for the window estimator, which has no covariance),
  ``_airspeed_scale_sigma``, ``_coordinated``, and ``_heading_spread_deg`` (the window
  estimator's quality figure; NaN for the filter, which has no window: its sigmas replace it).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from mavframes import frames
from mavframes.checks import residuals
from mavframes.frames import wind_estimate as we
from mavframes.frames import wind_filter as wf
from mavframes.tables import WIND_SOURCES, Aligned, Derived, Undefined

#: Airspeed kinds an autopilot may report in VFR_HUD.airspeed, by MAV_AUTOPILOT value.
#: ArduPilot reports EAS (its airspeed library works in EAS and scales by EAS2TAS); PX4 reports
#: calibrated / indicated airspeed. Others: CAS, as the MAVLink definition suggests.
AIRSPEED_KIND_BY_AUTOPILOT = {3: "EAS", 12: "CAS"}  # 3 ARDUPILOTMEGA, 12 PX4
DEFAULT_AIRSPEED_KIND = "CAS"


@dataclass(frozen=True)
class DeriveConfig:
    """Thresholds and execution settings of :func:`derive`."""

    min_airspeed_mps: float = frames.MIN_AIRSPEED_MPS
    min_groundspeed_mps: float = frames.MIN_GROUNDSPEED_MPS
    airspeed_kind: str = "auto"  # auto (from the autopilot type), EAS, CAS or TAS
    wind_source: str = "auto"  # auto | WIND | WIND_COV | estimate | none
    estimator: str = "filter"  # filter | window
    estimate_rate_hz: float = 2.0
    estimate_wind_walk_mps_per_sqrt_s: float = 0.2
    estimate_window_s: float = 60.0
    estimate_trim_alpha_deg: float = 3.0
    estimate_min_heading_spread_deg: float = 180.0
    estimate_hold_s: float = 300.0
    estimate_centred: bool = True  # replay (smoothed / centred); the live path is causal
    chunk_rows: int = 65536
    workers: int = max(1, min(4, os.cpu_count() or 1))


def map_chunks(
    fn: Callable[[slice], dict[str, np.ndarray]], n: int, chunk_rows: int, workers: int
) -> dict[str, np.ndarray]:
    """Run ``fn`` on row slices of ``[0, n)`` and assemble its columns (in a thread pool)."""
    slices = [slice(i, min(i + chunk_rows, n)) for i in range(0, n, chunk_rows)] or [slice(0, 0)]
    first = fn(slices[0])
    if len(slices) == 1:
        return first
    out = {k: np.empty((n,) + v.shape[1:], dtype=v.dtype) for k, v in first.items()}
    for k, v in first.items():
        out[k][slices[0]] = v

    def run(s: slice) -> None:
        for k, v in fn(s).items():
            out[k][s] = v

    if workers > 1:
        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(run, slices[1:]))
    else:
        for s in slices[1:]:
            run(s)
    return out


def airspeed_kind(aligned: Aligned, config: DeriveConfig) -> str:
    """EAS, CAS or TAS: what this vehicle's VFR_HUD.airspeed is."""
    if config.airspeed_kind != "auto":
        return config.airspeed_kind
    return AIRSPEED_KIND_BY_AUTOPILOT.get(aligned.vehicle.autopilot, DEFAULT_AIRSPEED_KIND)


def true_airspeed(aligned: Aligned, kind: str) -> np.ndarray:
    """The reported airspeed as TAS [m/s]: density from SCALED_PRESSURE, else ISA at altitude."""
    p, t = aligned.press_abs_pa, aligned.temperature_k
    p_isa, t_isa, _ = frames.isa(aligned.alt_amsl_m)
    measured = np.isfinite(p) & np.isfinite(t)
    p, t = np.where(measured, p, p_isa), np.where(measured, t, t_isa)
    rep = aligned.airspeed_reported
    if kind == "TAS":
        return rep.copy()
    if kind == "EAS":
        return frames.tas_from_eas(rep, frames.density(p, t))
    return frames.tas_from_cas(rep, p, t)


def _rows(a: Aligned, cfg: DeriveConfig, s: slice) -> dict[str, np.ndarray]:
    """Every derived column of rows ``s`` (pure: reads ``a``, returns new arrays)."""
    q = a.q_wxyz[s]
    R = frames.rot_body_from_ned(a.roll[s], a.pitch[s], a.yaw[s])
    has_q = np.isfinite(q).all(axis=-1)
    if has_q.any():
        R[has_q] = frames.rot_body_from_ned_from_quat(q[has_q])
    v_g, wind = a.v_ground_ned[s], a.wind_ned[s]
    ad = frames.air_data(R, v_g, wind, cfg.min_airspeed_mps)
    chi = frames.course(v_g, cfg.min_groundspeed_mps)
    locked = np.abs(np.cos(a.pitch[s])) < frames.GIMBAL_LOCK_COS
    yaw = np.where(locked, np.nan, a.yaw[s])
    wind_speed, wind_from = frames.meteo_from_wind_ned(wind)
    return {
        "R_body_from_ned": R,
        "v_ground_body": ad.v_ground_body,
        "wind_body": ad.wind_body,
        "v_air_body": ad.v_air_body,
        "v_air_ned": ad.v_air_ned,
        "groundspeed": frames.speed(v_g),
        "airspeed": ad.airspeed,
        "alpha": ad.alpha,
        "beta": ad.beta,
        "course": chi,
        "crab": frames.crab_angle(chi, yaw),
        "flight_path": frames.flight_path_angle(v_g, cfg.min_groundspeed_mps),
        "air_flight_path": ad.air_flight_path,
        "air_flight_path_wings_level": a.pitch[s] - ad.alpha,
        "wind_speed": wind_speed,
        "wind_from_deg": wind_from,
        "locked": locked,
    }


AIR_COLUMNS = (
    "v_air_body",
    "v_air_ned",
    "airspeed",
    "alpha",
    "beta",
    "air_flight_path",
    "air_flight_path_wings_level",
)


AnyEstimate = we.WindEstimate | wf.WindFilterEstimate


def filter_config(cfg: DeriveConfig) -> wf.WindFilterConfig:
    """The wind filter's settings of a :class:`DeriveConfig`."""
    return wf.WindFilterConfig(
        rate_hz=cfg.estimate_rate_hz,
        wind_walk_mps_per_sqrt_s=cfg.estimate_wind_walk_mps_per_sqrt_s,
        min_airspeed_mps=cfg.min_airspeed_mps,
    )


def filter_inputs(aligned: Aligned, tas: np.ndarray, rows: np.ndarray | slice) -> tuple:
    """The wind filter's arguments for some rows: t, v_ground_ned, TAS, R, imbalance, -, p."""
    t = aligned.t_boot_s if np.isfinite(aligned.t_boot_s).all() else aligned.t_unix_s
    roll, pitch, omega = aligned.roll[rows], aligned.pitch[rows], aligned.omega_body[rows]
    R = frames.rot_body_from_ned(roll, pitch, aligned.yaw[rows])
    imb = wf.lateral_imbalance_mps2(roll, pitch, omega, tas[rows])
    return t[rows], aligned.v_ground_ned[rows], tas[rows], R, imb, None, omega[:, 0]


def estimate_wind(aligned: Aligned, tas: np.ndarray, cfg: DeriveConfig) -> AnyEstimate:
    """Batch wind estimate of one vehicle, segment by segment (the clock restarts at a reboot)."""
    n = len(aligned)
    t = aligned.t_boot_s if np.isfinite(aligned.t_boot_s).all() else aligned.t_unix_s
    fcfg = filter_config(cfg)
    parts = []
    for seg in np.unique(aligned.segment):
        rows = np.flatnonzero(aligned.segment == seg)
        tt = t[rows]
        order = rows[np.argsort(tt, kind="stable")] if np.any(np.diff(tt) < 0) else rows
        if cfg.estimator == "filter":
            est = wf.filter_wind(
                *filter_inputs(aligned, tas, order), smooth=cfg.estimate_centred, config=fcfg
            )
        else:
            est = we.estimate_wind(
                t[order],
                aligned.v_ground_ned[order],
                tas[order],
                roll=aligned.roll[order],
                pitch=aligned.pitch[order],
                yaw=aligned.yaw[order],
                alpha=np.deg2rad(cfg.estimate_trim_alpha_deg),
                window_s=cfg.estimate_window_s,
                centred=cfg.estimate_centred,
                min_heading_spread_deg=cfg.estimate_min_heading_spread_deg,
                min_airspeed=cfg.min_airspeed_mps,
                hold_s=cfg.estimate_hold_s,
            )
        parts.append((order, est))
    kind = wf.WindFilterEstimate if cfg.estimator == "filter" else we.WindEstimate
    fields = [f.name for f in dataclasses.fields(kind)]
    out = {}
    for name in fields:
        first = getattr(parts[0][1], name) if parts else np.zeros((0, 3) if "ned" in name else 0)
        arr = np.empty((n,) + first.shape[1:], dtype=first.dtype)
        for order, est in parts:
            arr[order] = getattr(est, name)
        out[name] = arr
    return kind(**out)


def online_estimator(cfg: DeriveConfig) -> we.OnlineWindEstimator | wf.OnlineWindFilter:
    """The live path's causal estimator with the same settings as :func:`estimate_wind`."""
    if cfg.estimator == "filter":
        return wf.OnlineWindFilter(filter_config(cfg))
    return we.OnlineWindEstimator(
        window_s=cfg.estimate_window_s,
        min_heading_spread_deg=cfg.estimate_min_heading_spread_deg,
        min_airspeed=cfg.min_airspeed_mps,
        hold_s=cfg.estimate_hold_s,
    )


def estimate_columns(est: AnyEstimate, v_ground_ned: np.ndarray, tas: np.ndarray) -> dict:
    """The ``extra`` columns of either estimator (see the module docstring)."""
    n = len(est)
    nan = np.full(n, np.nan)
    if isinstance(est, wf.WindFilterEstimate):
        return {
            "wind_estimate_ned": est.wind_ned,
            "wind_estimate_mode": est.mode,
            "wind_estimate_heading_spread_deg": nan,
            "wind_estimate_residual_mps": est.residual_mps,
            "wind_estimate_airspeed_scale": est.airspeed_scale,
            "wind_estimate_sigma_ned": est.wind_sigma_ned,
            "wind_estimate_airspeed_scale_sigma": est.airspeed_scale_sigma,
            "wind_estimate_coordinated": est.coordinated,
        }
    with np.errstate(invalid="ignore"):
        residual = np.linalg.norm(v_ground_ned - est.wind_ned, axis=1) - est.airspeed_scale * tas
    return {
        "wind_estimate_ned": est.wind_ned,
        "wind_estimate_mode": est.mode,
        "wind_estimate_heading_spread_deg": est.heading_spread_deg,
        "wind_estimate_residual_mps": residual,
        "wind_estimate_airspeed_scale": est.airspeed_scale,
        "wind_estimate_sigma_ned": np.full((n, 3), np.nan),
        "wind_estimate_airspeed_scale_sigma": nan,
        "wind_estimate_coordinated": np.zeros(n, bool),
    }


def _with_estimate(aligned: Aligned, est: AnyEstimate, cfg: DeriveConfig) -> Aligned:
    """The aligned table with the estimate filling the rows the chosen wind source leaves empty."""
    if cfg.wind_source == "estimate":
        fill = np.ones(len(aligned), bool)
    elif cfg.wind_source == "auto":
        fill = aligned.wind_source == 0
    else:
        return aligned
    fill &= est.mode != we.MODE_NONE
    if not fill.any():
        return aligned
    wind, source = aligned.wind_ned.copy(), aligned.wind_source.copy()
    undefined = aligned.undefined.copy()
    wind[fill] = est.wind_ned[fill]
    approx = est.mode == we.MODE_HEADING_APPROX
    coasting = est.mode == wf.MODE_COASTING
    source[fill & ~approx] = WIND_SOURCES.index("estimate")
    source[fill & approx] = WIND_SOURCES.index("heading_approx")
    undefined[fill] &= ~np.uint32(Undefined.NO_WIND | Undefined.STALE_WIND)
    undefined[fill & approx] |= np.uint32(Undefined.WIND_APPROXIMATE)
    undefined[fill & coasting] |= np.uint32(Undefined.WIND_COASTING)
    return dataclasses.replace(aligned, wind_ned=wind, wind_source=source, undefined=undefined)


def derive(
    aligned: Aligned,
    config: DeriveConfig | None = None,
    wind_estimate: Callable[[Aligned, np.ndarray], AnyEstimate] | None = None,
) -> Derived:
    """Derive every chapter-2 quantity of one vehicle (see the module docstring).

    ``wind_estimate(aligned, tas)`` replaces the batch estimate when given (one row per row of
    ``aligned``; ``tas`` the reported airspeed as TAS): the live path passes its causal, online
    estimator.
    """
    cfg = config or DeriveConfig()
    tas = true_airspeed(aligned, airspeed_kind(aligned, cfg))
    extra: dict[str, np.ndarray] = {"airspeed_tas": tas}
    if aligned.vehicle.flies and np.isfinite(tas).any():
        estimate = wind_estimate or (lambda a, t: estimate_wind(a, t, cfg))
        est = estimate(aligned, tas)
        aligned = _with_estimate(aligned, est, cfg)
        extra.update(estimate_columns(est, aligned.v_ground_ned, tas))
    n = len(aligned)
    cols = map_chunks(lambda s: _rows(aligned, cfg, s), n, cfg.chunk_rows, cfg.workers)
    undefined = aligned.undefined.copy()
    locked = cols.pop("locked")
    undefined[locked] |= np.uint32(Undefined.GIMBAL_LOCK)
    with np.errstate(invalid="ignore"):
        slow = cols["airspeed"] < cfg.min_airspeed_mps
        v_g = aligned.v_ground_ned
        still = v_g[:, 0] ** 2 + v_g[:, 1] ** 2 < cfg.min_groundspeed_mps**2
    undefined[slow] |= np.uint32(Undefined.LOW_AIRSPEED)
    undefined[still] |= np.uint32(Undefined.LOW_GROUNDSPEED)
    if not aligned.vehicle.flies:
        for k in AIR_COLUMNS:
            cols[k][:] = np.nan
    derived = Derived(aligned=aligned, undefined=undefined, extra=extra, **cols)
    derived.extra.update(residuals(derived))
    return derived
