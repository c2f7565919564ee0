"""Cross-checks of the derived quantities against the autopilot's own, and the flags they raise.

Pure NumPy over a :class:`~mavframes.tables.Derived` table (its typed residuals and wind
estimate, computed by derive); flags are time spans during which a condition held for at least
a hold time:

* ``DEAD_PITOT``: the reported airspeed reads near zero while the ground speed is high;
* ``TRIANGLE_OPEN``: the wind triangle does not close, ``| |V_g - V_w| - TAS |`` beyond a limit;
* ``WIND_REVERSED``: the autopilot's wind points about 180 deg from the estimated wind (the
  from/toward convention bug);
* ``VELOCITY_MISMATCH``: the course of the ground velocity the frames use (LOCAL_POSITION_NED
  or GLOBAL_POSITION_INT) disagrees with the GPS's own course over ground (GPS_RAW_INT.cog): a
  velocity sent in the wrong axes or with a wrong sign;
* ``STALE``: an input the row needs (velocity, wind) is stale or missing;
* ``WIND_COASTING``: the wind filter has not been able to fuse a measurement for a while (the
  synthetic sideslip in a slip, a skid or while rolling; the airspeed when it is gated out): the
  estimate there is its prediction, not a measurement, and its sigma grows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavframes import frames
from mavframes.frames.wind_filter import WindEstimateMode
from mavframes.settings import setting, validate
from mavframes.tables import WIND_SOURCE_CODE, Derived, Flag, Undefined


@dataclass(frozen=True)
class CheckConfig:
    """``[checks]``: thresholds of the flags (speeds m/s, angles deg, times s); a condition
    must hold for ``hold_s`` to raise its flag."""

    dead_pitot_airspeed_mps: float = setting(
        3.0, ge=0, doc="DEAD_PITOT: the airspeed reads below this [m/s] ..."
    )
    dead_pitot_groundspeed_mps: float = setting(
        10.0, ge=0, doc="... while the ground speed is above this [m/s]."
    )
    triangle_residual_mps: float = setting(
        4.0, gt=0, doc="TRIANGLE_OPEN: | |V_g - V_w| - TAS | beyond this [m/s]."
    )
    reversed_angle_deg: float = setting(
        150.0,
        gt=0,
        le=180,
        doc="WIND_REVERSED: the autopilot's wind this far from the estimate [deg] (a reversed"
        " from/toward convention?) ...",
    )
    reversed_min_wind_mps: float = setting(
        2.0, ge=0, doc="... while both winds are stronger than this [m/s]."
    )
    mismatch_angle_deg: float = setting(
        45.0,
        gt=0,
        le=180,
        doc="VELOCITY_MISMATCH: the velocity's course this far from the GPS's course over"
        " ground [deg] ...",
    )
    mismatch_min_groundspeed_mps: float = setting(
        5.0, ge=0, doc="... while the ground speed is above this [m/s]."
    )
    hold_s: float = setting(5.0, ge=0, doc="A condition must hold this long to raise its flag [s].")
    merge_gap_s: float = setting(30.0, ge=0, doc="Spans of one flag this close are one span [s].")

    def __post_init__(self) -> None:
        validate(self)


def timeline_s(d: Derived) -> np.ndarray:
    """Seconds for spans: the boot clock where every row has it, else the wall clock."""
    t = d.aligned.t_boot_s
    return t if np.isfinite(t).all() else d.aligned.t_unix_s


def spans(
    condition: np.ndarray,
    t_s: np.ndarray,
    hold_s: float,
    merge_gap_s: float = 0.0,
    segment: np.ndarray | None = None,
) -> list[tuple[int, int]]:
    """Runs of True in ``condition`` lasting at least ``hold_s`` (rows ``[start, stop)``).

    Runs that last long enough and follow each other within ``merge_gap_s`` (from the last row
    of one to the first of the next, forward in time and in the same ``segment``, i.e. boot)
    are one span: a fault that keeps coming back is one flag.
    """
    c = np.concatenate([[False], np.asarray(condition, bool), [False]])
    edges = np.flatnonzero(np.diff(c.astype(np.int8)))
    starts, stops = edges[::2], edges[1::2]
    if len(starts) == 0:
        return []
    dur = t_s[stops - 1] - t_s[starts]
    keep = dur >= hold_s
    starts, stops = starts[keep], stops[keep]
    if len(starts) > 1 and merge_gap_s > 0:
        gap = t_s[starts[1:]] - t_s[stops[:-1] - 1]
        joined = (gap >= 0) & (gap < merge_gap_s)
        if segment is not None:
            joined &= segment[starts[1:]] == segment[stops[:-1] - 1]
        first = np.concatenate([[True], ~joined])
        last = np.concatenate([~joined, [True]])
        starts, stops = starts[first], stops[last]
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def _flags(kind: str, d: Derived, cond: np.ndarray, cfg: CheckConfig, detail) -> list[Flag]:
    t = timeline_s(d)
    v = d.vehicle
    cond = np.asarray(cond, bool)

    def held(a: int, b: int) -> np.ndarray:
        # The rows of a (merged) span where the condition held: what its detail describes.
        return a + np.flatnonzero(cond[a:b])

    return [
        Flag(kind, v.sysid, v.compid, a, b, float(t[a]), float(t[b - 1]), detail(held(a, b)))
        for a, b in spans(cond, t, cfg.hold_s, cfg.merge_gap_s, d.aligned.segment)
    ]


def check(d: Derived, config: CheckConfig | None = None) -> list[Flag]:
    """Every flag of one vehicle's table, in time order."""
    cfg = config or CheckConfig()
    a = d.aligned
    flags: list[Flag] = []
    with np.errstate(invalid="ignore"):
        if d.vehicle.flies:
            dead = (a.airspeed_reported < cfg.dead_pitot_airspeed_mps) & (
                d.groundspeed_3d > cfg.dead_pitot_groundspeed_mps
            )
            flags += _flags(
                "DEAD_PITOT",
                d,
                dead,
                cfg,
                lambda s: (
                    f"airspeed reads {np.nanmax(a.airspeed_reported[s]):.1f} m/s at most "
                    f"while ground speed is {np.nanmedian(d.groundspeed_3d[s]):.1f} m/s"
                ),
            )
            res = d.residuals.airspeed_minus_tas_mps
            open_ = np.abs(res) > cfg.triangle_residual_mps
            flags += _flags(
                "TRIANGLE_OPEN",
                d,
                open_,
                cfg,
                lambda s: f"|V_g - V_w| - TAS is {np.nanmedian(res[s]):+.1f} m/s (median)",
            )
        w_est = d.wind_estimate.wind_ned[:, :2]
        w_ap = a.wind_autopilot_ned[:, :2]
        dot = np.sum(w_est * w_ap, axis=-1)
        norm = np.linalg.norm(w_est, axis=-1) * np.linalg.norm(w_ap, axis=-1)
        angle = np.rad2deg(np.arccos(np.clip(dot / norm, -1.0, 1.0)))
        strong = (np.linalg.norm(w_est, axis=-1) > cfg.reversed_min_wind_mps) & (
            np.linalg.norm(w_ap, axis=-1) > cfg.reversed_min_wind_mps
        )
        reversed_ = strong & (angle > cfg.reversed_angle_deg)
        flags += _flags(
            "WIND_REVERSED",
            d,
            reversed_,
            cfg,
            lambda s: f"autopilot wind {np.nanmedian(angle[s]):.0f} deg from the estimate",
        )
        diff = np.rad2deg(np.abs(frames.wrap_pi(d.course - a.gps_course_rad)))
        fast = a.gps_groundspeed_mps > cfg.mismatch_min_groundspeed_mps
        mismatch = fast & (diff > cfg.mismatch_angle_deg)
    flags += _flags(
        "VELOCITY_MISMATCH",
        d,
        mismatch,
        cfg,
        lambda s: (
            f"course of the ground velocity is {np.nanmedian(diff[s]):.0f} deg from"
            " GPS_RAW_INT's course over ground (median)"
        ),
    )
    est = d.wind_estimate
    in_use = d.wind_source == WIND_SOURCE_CODE["estimate"]

    def _coast_detail(s: slice) -> str:
        sig = np.fmax(est.wind_sigma_ned[s, 0], est.wind_sigma_ned[s, 1])
        worst = np.nanmax(sig) if np.isfinite(sig).any() else np.nan
        use = "the wind in use" if in_use[s].any() else "a cross-check only"
        return f"the wind estimate ({use}) predicts only; sigma up to {worst:.2f} m/s"

    flags += _flags("WIND_COASTING", d, est.mode == WindEstimateMode.COASTING, cfg, _coast_detail)
    needed = Undefined.STALE_VELOCITY | Undefined.STALE_WIND
    stale = (d.undefined & np.uint32(needed)) != 0
    flags += _flags(
        "STALE",
        d,
        stale,
        cfg,
        lambda s: Undefined.describe(int(np.bitwise_or.reduce(d.undefined[s]) & needed)),
    )
    return sorted(flags, key=lambda f: f.t_start_s)


def check_vehicles(
    vehicles: list[Derived], config: CheckConfig | None = None
) -> dict[str, list[Flag]]:
    """The flags of every vehicle's table, keyed by :attr:`~mavframes.tables.Vehicle.key`."""
    return {d.vehicle.key: check(d, config) for d in vehicles}
