"""Aligned inputs -> every chapter-2 quantity (:class:`~mavframes.tables.Derived`).

Calls only :mod:`mavframes.frames`; knows nothing of MAVLink or Rerun. Work is vectorised over
rows and split into chunks that run on a small thread pool (NumPy releases the GIL), so a long
log uses every core and the temporaries stay in cache.

Choices stated once:

* The attitude matrix comes from ATTITUDE_QUATERNION where that message is present (valid at
  pitch +-90 deg), else from ATTITUDE's Euler angles. At gimbal lock the roll and yaw columns
  are NaN (flag ``GIMBAL_LOCK``) and so is the crab angle, which needs a heading.
* The airspeed of the wind triangle is ``|V_g - V_w|`` (a true airspeed, ``airspeed_tas``); the
  autopilot's own reported airspeed is shown beside it, and converted to TAS
  (``airspeed_reported_tas``) from its kind (:func:`airspeed_kind`): ``[derive] airspeed_kind``,
  or (auto) the autopilot type's, which ``align`` recorded; the derived table's
  ``aligned.sources.airspeed_kind`` is the kind used.
* A vehicle that does not fly gets no air data (flag ``NOT_AIRCRAFT``), but course, ground speed
  and the wind are still derived.
* The wind estimate runs whenever a flying vehicle reports an airspeed: it fills the rows
  without an autopilot wind (``wind_source`` auto) or every row (``estimate``), and always goes
  to ``wind_estimate`` for the cross-check. The wind used and its source per row are
  ``Derived.wind_ned`` / ``wind_source``; ``Aligned`` keeps the autopilot's own. It is fed the
  reported airspeed converted to TAS, the attitude and the body rates, never the autopilot's own
  wind or AOA_SSA, so that it stays an independent witness. The estimator is the recursive
  filter of :mod:`mavframes.frames.wind_filter` (replay smooths it, live filters causally; rows
  where it coasts get ``WIND_COASTING``), kept as its own typed
  :class:`~mavframes.frames.wind_filter.WindFilterEstimate`.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from mavframes import frames
from mavframes.frames import wind_filter as wf
from mavframes.settings import setting, validate
from mavframes.tables import WIND_SOURCE_CODE, Aligned, Derived, Residuals, Undefined, read_only

#: What ``[derive] airspeed_kind`` may be (auto: from the autopilot type).
AIRSPEED_KINDS = ("auto", "EAS", "CAS", "TAS")


@dataclass(frozen=True)
class DeriveConfig:
    """``[derive]``: thresholds of the derived quantities and the wind estimate's settings.

    ``airspeed_kind`` is what VFR_HUD.airspeed is (auto: the autopilot type's, ArduPilot EAS,
    PX4 CAS). The last three fields are how derive runs, not settings of a file.
    """

    min_airspeed_mps: float = setting(
        frames.MIN_AIRSPEED_MPS,
        gt=0,
        doc="Below it alpha, beta, gamma_a are undefined [m/s] (bench pitot noise is ~3 m/s).",
    )
    min_groundspeed_mps: float = setting(
        frames.MIN_GROUNDSPEED_MPS,
        gt=0,
        doc="Below it course (horizontal) and gamma (3D) are undefined [m/s].",
    )
    airspeed_kind: str = setting(
        "auto",
        choices=AIRSPEED_KINDS,
        doc="What VFR_HUD.airspeed is: auto (by the autopilot: ArduPilot EAS, PX4 CAS, others"
        " CAS), EAS, CAS or TAS.",
    )
    estimate_rate_hz: float = setting(2.0, gt=0, le=50, doc="The wind filter's rate [Hz].")
    estimate_wind_walk_mps_per_sqrt_s: float = setting(
        0.2, gt=0, doc="How fast the wind filter lets the wind wander [m/s per sqrt(s)]."
    )
    estimate_centred: bool = setting(True, toml=False)  # replay; the live path is causal
    chunk_rows: int = setting(65536, ge=1, toml=False)
    workers: int = setting(max(1, min(4, os.cpu_count() or 1)), ge=1, toml=False)

    def __post_init__(self) -> None:
        validate(self)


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


def airspeed_kind(aligned: Aligned, cfg: DeriveConfig) -> str:
    """EAS, CAS or TAS: what the reported airspeed is, ``[derive] airspeed_kind`` unless it is
    ``auto``; then the autopilot type's, which ``align`` recorded (``sources.airspeed_kind``)."""
    return aligned.sources.airspeed_kind if cfg.airspeed_kind == "auto" else cfg.airspeed_kind


def with_airspeed_kind(aligned: Aligned, cfg: DeriveConfig) -> Aligned:
    """``aligned`` whose ``sources.airspeed_kind`` is :func:`airspeed_kind` (the same object if
    it is already; else a copy sharing the columns)."""
    kind = airspeed_kind(aligned, cfg)
    if kind == aligned.sources.airspeed_kind:
        return aligned
    sources = dataclasses.replace(aligned.sources, airspeed_kind=kind)
    return dataclasses.replace(aligned, sources=sources)


def true_airspeed(aligned: Aligned) -> np.ndarray:
    """The reported airspeed as TAS [m/s], of the kind in ``aligned.sources`` (see
    :func:`with_airspeed_kind`); density from SCALED_PRESSURE where it is fresh, else ISA at
    the altitude."""
    kind = aligned.sources.airspeed_kind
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


def _rows(a: Aligned, wind_ned: np.ndarray, cfg: DeriveConfig, s: slice) -> dict[str, np.ndarray]:
    """Every derived column of rows ``s`` (pure: reads ``a`` and the wind used, returns new
    arrays)."""
    q = a.q_wxyz[s]
    R = frames.rot_body_from_ned(a.roll[s], a.pitch[s], a.yaw[s])
    has_q = np.isfinite(q).all(axis=-1)
    if has_q.any():
        R[has_q] = frames.rot_body_from_ned_from_quat(q[has_q])
    v_g, wind = a.v_ground_ned[s], wind_ned[s]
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
        "groundspeed_3d": frames.speed(v_g),
        "airspeed_tas": ad.airspeed,
        "alpha": ad.alpha,
        "beta": ad.beta,
        "course": chi,
        "crab": frames.crab_angle(chi, yaw),
        "flight_path": frames.flight_path_angle(v_g, cfg.min_groundspeed_mps),
        "air_flight_path": ad.air_flight_path,
        "air_flight_path_wings_level": a.pitch[s] - ad.alpha,
        "wind_speed_horizontal": wind_speed,
        "wind_from_deg": wind_from,
        "locked": locked,
    }


AIR_COLUMNS = (
    "v_air_body",
    "v_air_ned",
    "airspeed_tas",
    "alpha",
    "beta",
    "air_flight_path",
    "air_flight_path_wings_level",
)


def filter_config(cfg: DeriveConfig) -> wf.WindFilterConfig:
    """The wind filter's settings of a :class:`DeriveConfig`."""
    return wf.WindFilterConfig(
        rate_hz=cfg.estimate_rate_hz,
        wind_walk_mps_per_sqrt_s=cfg.estimate_wind_walk_mps_per_sqrt_s,
        min_airspeed_mps=cfg.min_airspeed_mps,
    )


def filter_inputs(aligned: Aligned, tas: np.ndarray, rows: np.ndarray | slice) -> tuple:
    """The wind filter's arguments for some rows: t, v_ground_ned, TAS, R, the lateral
    imbalance, the IMU's lateral specific force (NaN where the log has none), the roll rate."""
    t = aligned.t_boot_s if np.isfinite(aligned.t_boot_s).all() else aligned.t_unix_s
    roll, pitch, omega = aligned.roll[rows], aligned.pitch[rows], aligned.omega_body[rows]
    R = frames.rot_body_from_ned(roll, pitch, aligned.yaw[rows])
    imb = wf.lateral_imbalance_mps2(roll, pitch, omega, tas[rows])
    fy = aligned.lateral_accel_mps2[rows]
    return t[rows], aligned.v_ground_ned[rows], tas[rows], R, imb, fy, omega[:, 0]


def estimate_wind(aligned: Aligned, tas: np.ndarray, cfg: DeriveConfig) -> wf.WindFilterEstimate:
    """Batch wind estimate of one vehicle, segment by segment (the clock restarts at a reboot)."""
    n = len(aligned)
    t = aligned.t_boot_s if np.isfinite(aligned.t_boot_s).all() else aligned.t_unix_s
    fcfg = filter_config(cfg)
    out = wf.no_estimate(n)
    cols = {f.name: getattr(out, f.name) for f in dataclasses.fields(out)}
    for seg in np.unique(aligned.segment):
        rows = np.flatnonzero(aligned.segment == seg)
        tt = t[rows]
        order = rows[np.argsort(tt, kind="stable")] if np.any(np.diff(tt) < 0) else rows
        est = wf.filter_wind(
            *filter_inputs(aligned, tas, order), smooth=cfg.estimate_centred, config=fcfg
        )
        for name, arr in cols.items():
            arr[order] = getattr(est, name)
    return wf.WindFilterEstimate(**cols)


def online_estimator(cfg: DeriveConfig) -> wf.OnlineWindFilter:
    """The live path's causal filter with the same settings as :func:`estimate_wind`."""
    return wf.OnlineWindFilter(filter_config(cfg))


def online_estimate(
    estimator: wf.OnlineWindFilter, aligned: Aligned, tas: np.ndarray
) -> wf.WindFilterEstimate:
    """The next rows of a live, causal estimate (in order)."""
    return estimator.update_many(*filter_inputs(aligned, tas, slice(None)))


def no_estimate(n: int) -> wf.WindFilterEstimate:
    """The estimate of ``n`` rows where it did not run: NaN, mode none."""
    return wf.no_estimate(n)


def wind_used(
    aligned: Aligned, est: wf.WindFilterEstimate
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The wind the triangle uses, its source per row, and the undefined flags that follow.

    ``auto``: the autopilot's where it has one, else the estimate; ``WIND`` / ``WIND_COV``: that
    message's; ``estimate``: the estimate everywhere; ``none``: none. Rows the estimate fills
    lose ``NO_WIND`` / ``STALE_WIND``; rows where the filter coasts get ``WIND_COASTING``.
    """
    choice = aligned.sources.wind_choice
    use_messages = choice == "auto" or choice in ("WIND", "WIND_COV")
    if use_messages:
        wind, source = aligned.wind_autopilot_ned.copy(), aligned.wind_autopilot_source.copy()
    else:
        wind = np.full((len(aligned), 3), np.nan)
        source = np.zeros(len(aligned), np.int8)
    undefined = aligned.undefined.copy()
    if choice == "estimate":
        fill = np.ones(len(aligned), bool)
    elif choice == "auto":
        fill = source == 0
    else:
        return wind, source, undefined
    fill &= est.mode != wf.WindEstimateMode.NONE
    wind[fill] = est.wind_ned[fill]
    coasting = est.mode == wf.WindEstimateMode.COASTING
    source[fill] = WIND_SOURCE_CODE["estimate"]
    undefined[fill] &= ~np.uint32(Undefined.NO_WIND | Undefined.STALE_WIND)
    undefined[fill & coasting] |= np.uint32(Undefined.WIND_COASTING)
    return wind, source, undefined


def residuals(
    a: Aligned, cols: dict[str, np.ndarray], tas: np.ndarray, est: wf.WindFilterEstimate
) -> Residuals:
    """Per-row cross-checks of derived against the autopilot's own quantities."""
    horizontal = est.wind_ned[:, :2] - a.wind_autopilot_ned[:, :2]
    return Residuals(
        alpha_minus_aoa=frames.wrap_pi(cols["alpha"] - a.aoa_autopilot),
        beta_minus_ssa=frames.wrap_pi(cols["beta"] - a.ssa_autopilot),
        airspeed_minus_tas_mps=cols["airspeed_tas"] - tas,
        wind_estimate_minus_autopilot_mps=np.linalg.norm(horizontal, axis=1),
    )


def derive(
    aligned: Aligned,
    config: DeriveConfig | None = None,
    wind_estimate: Callable[[Aligned, np.ndarray], wf.WindFilterEstimate] | None = None,
) -> Derived:
    """Derive every chapter-2 quantity of one vehicle (see the module docstring).

    ``wind_estimate(aligned, tas)`` replaces the batch estimate when given (one row per row of
    ``aligned``; ``tas`` the reported airspeed as TAS): the live path passes its causal, online
    estimator. ``aligned`` is not changed.
    """
    cfg = config or DeriveConfig()
    aligned = with_airspeed_kind(aligned, cfg)
    n = len(aligned)
    tas = true_airspeed(aligned)
    if aligned.vehicle.flies and np.isfinite(tas).any():
        estimate = wind_estimate or (lambda a, t: estimate_wind(a, t, cfg))
        est = estimate(aligned, tas)
    else:
        est = no_estimate(n)
    wind, source, undefined = wind_used(aligned, est)
    cols = map_chunks(lambda s: _rows(aligned, wind, cfg, s), n, cfg.chunk_rows, cfg.workers)
    locked = cols.pop("locked")
    undefined[locked] |= np.uint32(Undefined.GIMBAL_LOCK)
    with np.errstate(invalid="ignore"):
        slow = cols["airspeed_tas"] < cfg.min_airspeed_mps
        v_g = aligned.v_ground_ned
        still = v_g[:, 0] ** 2 + v_g[:, 1] ** 2 < cfg.min_groundspeed_mps**2
    undefined[slow] |= np.uint32(Undefined.LOW_AIRSPEED)
    undefined[still] |= np.uint32(Undefined.LOW_GROUNDSPEED)
    if not aligned.vehicle.flies:
        for k in AIR_COLUMNS:
            cols[k][:] = np.nan
    return read_only(
        Derived(
            aligned=aligned,
            wind_ned=wind,
            wind_source=source,
            airspeed_reported_tas=tas,
            wind_estimate=est,
            residuals=residuals(aligned, cols, tas, est),
            undefined=undefined,
            **cols,
        )
    )
