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

Each statistic's field of :class:`VehicleStats` carries the columns it fills in ``batch``'s
flights table (:data:`mavframes.fleet.FLIGHT_COLUMNS`): their names, Arrow types and meanings
(:data:`STAT_COLUMNS`), and :func:`stat_values` gives their values.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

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
class StatColumn:
    """A column of the flights table that a statistic fills: its name, Arrow type (as pyarrow
    writes it: ``int32``, ``int64``, ``double``, ``string``, ``bool``, ``timestamp[us, tz=UTC]``)
    and meaning."""

    name: str
    arrow: str
    doc: str


def _columns(
    columns: tuple[StatColumn, ...], values: Callable[[Any], tuple[Any, ...]], **kw: Any
) -> Any:
    """A statistic's field, filling ``columns`` with ``values(its value)``."""
    return field(metadata={"columns": columns, "values": values}, **kw)


def _column(name: str, arrow: str, doc: str, encode: Callable[[Any], Any] = lambda v: v) -> Any:
    """A statistic's field filling one column (with ``encode(its value)``)."""
    return _columns((StatColumn(name, arrow, doc),), lambda v: (encode(v),))


def _residual(name: str, unit: str) -> Any:
    """A :class:`Residual`'s field: its median, median and 95th percentile of the magnitude,
    and its rows."""
    return _columns(
        (
            StatColumn(f"{name}_median_{unit}", "double", f"{name}: signed median [{unit}]"),
            StatColumn(f"{name}_median_abs_{unit}", "double", f"{name}: median of |.| [{unit}]"),
            StatColumn(
                f"{name}_p95_abs_{unit}", "double", f"{name}: 95th percentile of |.| [{unit}]"
            ),
            StatColumn(f"{name}_samples", "int64", f"{name}: rows where it is defined"),
        ),
        lambda r: (r.median, r.median_abs, r.p95_abs, r.samples),
    )


def _flag_totals(totals: dict[str, FlagTotal]) -> tuple[Any, ...]:
    kinds = [totals.get(k, FlagTotal()) for k in FLAG_KINDS]
    return tuple(v for t in kinds for v in (t.spans, t.total_s))


def _unix_us(t_unix_s: float) -> int | None:
    return None if np.isnan(t_unix_s) else int(t_unix_s * 1e6)


@dataclass(frozen=True)
class VehicleStats:
    """The statistics of one vehicle's table (see the module docstring), each with the flights
    columns it fills."""

    sysid: int = _column(
        "sysid", "int32", "MAVLink system id of the vehicle (null: no vehicle in the log)"
    )
    compid: int = _column("compid", "int32", "MAVLink component id of the vehicle")
    vehicle_type: str = _column(
        "vehicle_type", "string", "MAV_TYPE name from the HEARTBEAT, e.g. FIXED_WING"
    )
    autopilot: str = _column("autopilot", "string", "MAV_AUTOPILOT name, e.g. ARDUPILOTMEGA")
    flies: bool = _column("flies", "bool", "an aircraft (air data derived)")
    rows: int = _column("rows", "int64", "attitude samples (rows in rows/)")
    start_unix_s: float = _column(
        "start_time", "timestamp[us, tz=UTC]", "wall clock of the first attitude sample", _unix_us
    )
    duration_s: float = _column(
        "duration_s", "double", "time the samples span on the boot clock, per segment [s]"
    )
    wind_mean_n_mps: float = _column(
        "wind_mean_n_mps", "double", "mean wind vector, north (toward) [m/s]"
    )
    wind_mean_e_mps: float = _column(
        "wind_mean_e_mps", "double", "mean wind vector, east (toward) [m/s]"
    )
    wind_mean_speed_mps: float = _column(
        "wind_mean_speed_mps", "double", "speed of the mean wind vector [m/s]"
    )
    wind_mean_from_deg: float = _column(
        "wind_mean_from_deg", "double", "direction the mean wind blows from [deg]"
    )
    wind_max_mps: float = _column("wind_max_mps", "double", "largest horizontal wind speed [m/s]")
    wind_source: str = _column("wind_source", "string", "wind source most rows used")
    airspeed_scale: float = field()  # the flights table has the calibration's (with its sigma)
    airspeed_scale_samples: int = _column(
        "airspeed_scale_samples", "int64", "rows where k was fitted"
    )
    alpha_minus_aoa_deg: Residual = _residual("alpha_minus_aoa", "deg")
    beta_minus_ssa_deg: Residual = _residual("beta_minus_ssa", "deg")
    airspeed_residual_mps: Residual = _residual("airspeed_residual", "mps")
    wind_estimate_minus_autopilot_mps: Residual = _residual("wind_estimate_minus_autopilot", "mps")
    flags: dict[str, FlagTotal] = _columns(
        tuple(
            c
            for k in FLAG_KINDS
            for c in (
                StatColumn(f"flag_{k.lower()}_spans", "int64", f"{k}: spans raised"),
                StatColumn(f"flag_{k.lower()}_s", "double", f"{k}: total duration [s]"),
            )
        ),
        _flag_totals,
        default_factory=dict,
    )


#: The flights columns of each statistic (by its field of :class:`VehicleStats`), in order.
STAT_COLUMNS: dict[str, tuple[StatColumn, ...]] = {
    f.name: f.metadata["columns"] for f in fields(VehicleStats) if "columns" in f.metadata
}


def stat_values(st: VehicleStats) -> dict[str, Any]:
    """The value of every column of :data:`STAT_COLUMNS` (NaN where undefined)."""
    out: dict[str, Any] = {}
    for f in fields(st):
        if "columns" in f.metadata:
            values = f.metadata["values"](getattr(st, f.name))
            out.update(zip((c.name for c in f.metadata["columns"]), values, strict=True))
    return out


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
