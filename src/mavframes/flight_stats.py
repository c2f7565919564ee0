"""Per-vehicle statistics of one flight: the numbers ``info`` prints and ``batch`` tabulates.

Pure NumPy over a :class:`~mavframes.tables.Derived` table and its flags; nothing here prints.
Units are in the names (``_s``, ``_m``, ``_mps``, ``_deg``); a statistic that cannot be computed
is NaN (or ``None`` for text), never a made-up number:

* time: ``start_unix_s`` is the wall clock of the vehicle's first attitude sample;
  ``duration_s`` is the time the vehicle's samples span on its boot clock, summed over its clock
  segments (a reboot starts a new one), or on the wall clock where the boot clock is missing;
* wind: over the rows where the wind of the triangle (``Derived.wind_ned``, toward) is defined, its
  horizontal mean vector (north, east), the speed and "from" direction of that mean
  (:func:`mavframes.frames.meteo_from_wind_ned`), the largest horizontal speed, and the source
  most rows used;
* airspeed scale: the median of the wind estimate's fitted scale ``k`` (``V_a = k V_reported``)
  over the rows where it was fitted (the filter's modes FILTER and SMOOTHED), with the number
  of such rows;
* residuals: for alpha - AOA, beta - SSA, ``|V_g - V_w| - TAS`` and ``|estimate - autopilot
  wind|``, the signed median, the median and 95th percentile of the magnitude, and the number of
  rows where the residual is defined (the estimate-vs-autopilot one over fitted rows only, not
  where the filter coasts);
* flags: per kind of :data:`mavframes.tables.FLAG_KINDS`, how many spans and their total
  duration [s].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mavframes import frames
from mavframes.checks import timeline_s
from mavframes.frames import wind_filter as wf
from mavframes.tables import FLAG_KINDS, WIND_SOURCES, Derived, Flag


@dataclass(frozen=True)
class Residual:
    """Statistics of one residual column over the rows where it is defined (unit of the column)."""

    median: float
    median_abs: float
    p95_abs: float
    samples: int

    @classmethod
    def of(cls, r: np.ndarray | None) -> Residual:
        if r is None:
            return cls(np.nan, np.nan, np.nan, 0)
        r = r[np.isfinite(r)]
        if not r.size:
            return cls(np.nan, np.nan, np.nan, 0)
        a = np.abs(r)
        return cls(
            float(np.median(r)), float(np.median(a)), float(np.percentile(a, 95)), int(r.size)
        )


@dataclass(frozen=True)
class FlagTotal:
    """How often a kind of flag was raised and for how long in all [s]."""

    spans: int = 0
    total_s: float = 0.0


@dataclass(frozen=True)
class VehicleStats:
    """The statistics of one vehicle's table (see the module docstring)."""

    sysid: int
    compid: int
    vehicle_type: str
    autopilot: str
    flies: bool
    rows: int
    start_unix_s: float
    duration_s: float
    wind_mean_n_mps: float
    wind_mean_e_mps: float
    wind_mean_speed_mps: float
    wind_mean_from_deg: float
    wind_max_mps: float
    wind_source: str
    airspeed_scale: float
    airspeed_scale_samples: int
    alpha_minus_aoa_deg: Residual
    beta_minus_ssa_deg: Residual
    airspeed_residual_mps: Residual
    wind_estimate_minus_autopilot_mps: Residual
    flags: dict[str, FlagTotal] = field(default_factory=dict)


def _duration_s(d: Derived) -> float:
    a = d.aligned
    t = timeline_s(d)
    total = 0.0
    for seg in np.unique(a.segment):
        ts = t[a.segment == seg]
        ts = ts[np.isfinite(ts)]
        if ts.size:
            total += float(ts.max() - ts.min())
    return total if len(d) else np.nan


def vehicle_stats(d: Derived, flags: list[Flag]) -> VehicleStats:
    """The statistics of one vehicle's derived table and its flags."""
    a, r, est, v = d.aligned, d.residuals, d.wind_estimate, d.vehicle
    w = d.wind_ned[:, :2]
    ok = np.isfinite(w).all(axis=1)
    mean = w[ok].mean(axis=0) if ok.any() else np.full(2, np.nan)
    speed, from_deg = frames.meteo_from_wind_ned(np.array([mean[0], mean[1], 0.0]))
    counts = np.bincount(d.wind_source, minlength=len(WIND_SOURCES)) if len(d) else None
    source = WIND_SOURCES[int(np.argmax(counts))] if counts is not None else "none"
    fit_modes = (wf.WindEstimateMode.FILTER, wf.WindEstimateMode.SMOOTHED)
    fitted = np.isin(est.mode, fit_modes) & np.isfinite(est.airspeed_scale)
    posed = np.isin(est.mode, fit_modes)
    totals: dict[str, FlagTotal] = {k: FlagTotal() for k in FLAG_KINDS}
    for f in flags:
        t = totals.get(f.kind, FlagTotal())
        totals[f.kind] = FlagTotal(t.spans + 1, t.total_s + f.duration_s)
    t_unix = a.t_unix_s[np.isfinite(a.t_unix_s)]
    return VehicleStats(
        sysid=v.sysid,
        compid=v.compid,
        vehicle_type=v.type_name,
        autopilot=v.autopilot_name,
        flies=v.flies,
        rows=len(d),
        start_unix_s=float(t_unix[0]) if t_unix.size else np.nan,
        duration_s=_duration_s(d),
        wind_mean_n_mps=float(mean[0]),
        wind_mean_e_mps=float(mean[1]),
        wind_mean_speed_mps=float(speed) if ok.any() else np.nan,
        wind_mean_from_deg=float(from_deg),
        wind_max_mps=(
            float(np.nanmax(d.wind_speed_horizontal))
            if np.isfinite(d.wind_speed_horizontal).any()
            else np.nan
        ),
        wind_source=source,
        airspeed_scale=float(np.median(est.airspeed_scale[fitted])) if fitted.any() else np.nan,
        airspeed_scale_samples=int(fitted.sum()),
        alpha_minus_aoa_deg=Residual.of(np.rad2deg(r.alpha_minus_aoa)),
        beta_minus_ssa_deg=Residual.of(np.rad2deg(r.beta_minus_ssa)),
        airspeed_residual_mps=Residual.of(r.airspeed_minus_tas_mps),
        wind_estimate_minus_autopilot_mps=Residual.of(
            np.where(posed, r.wind_estimate_minus_autopilot_mps, np.nan)
        ),
        flags=totals,
    )
