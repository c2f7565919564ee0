"""Airspeed calibration users can apply: the wind filter's fitted scale as a parameter change.

The filter fits ``k`` with ``V_a,true = k * TAS`` (TAS: the reported airspeed converted with the
density, see :func:`mavframes.derive.true_airspeed`), with a 1-sigma uncertainty from its
covariance. A pitot's airspeed goes as the square root of its differential pressure, and:

* ArduPilot scales the pressure: ``airspeed = sqrt(ARSPD_RATIO * dp)``, so the ratio that makes
  the reported airspeed true is ``ARSPD_RATIO_new = ARSPD_RATIO_old * k**2``;
* PX4 scales the airspeed: ``ASPD_SCALE_1_new = ASPD_SCALE_1_old * k`` (``ASPD_SCALE``
  before PX4 1.13).

The old value comes from the log's PARAM_VALUE messages when it carries them. A change is only
suggested when the scale is well determined (``sigma_k <= MAX_SCALE_SIGMA``) and differs from 1
by more than two sigmas; ``k`` also absorbs an error of the density (a wrong outside air
temperature), which the text says.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from mavframes.tables import Derived

#: A scale with a larger 1-sigma [fraction] is not well determined (too few turns).
MAX_SCALE_SIGMA = 0.0075
#: MAV_AUTOPILOT values.
AUTOPILOT_ARDUPILOT, AUTOPILOT_PX4 = 3, 12


@dataclass(frozen=True)
class AirspeedCalibration:
    """The fitted airspeed scale and what to do about it."""

    scale: float  # k, V_a,true = k TAS
    scale_sigma: float  # 1 sigma of k
    well_determined: bool
    change: bool  # a change is suggested (well determined and |k - 1| > 2 sigma)
    param: str | None  # ARSPD_RATIO, ASPD_SCALE_1, or None (other autopilots)
    old_value: float | None  # from the log's PARAM_VALUE, when it has it
    new_value: float | None

    @property
    def text(self) -> str:
        """One line for ``info`` and the summaries."""
        k, s = self.scale, self.scale_sigma
        head = f"airspeed scale k = {k:.4f} +- {s:.4f} (true = k x reported, 1 sigma)"
        if not self.well_determined:
            return f"{head}: not well determined (needs sigma <= {MAX_SCALE_SIGMA:.4f}; more turns)"
        if not self.change:
            return f"{head}: agrees with 1, no calibration change"
        how = {"ARSPD_RATIO": f"x k^2 = x {k * k:.4f}"}.get(self.param, f"x k = x {k:.4f}")
        if self.param is None:
            return f"{head}: the reported airspeed reads {100 * (1 / k - 1):+.1f} % off"
        if self.old_value is None:
            return f"{head}: multiply {self.param} {how} (not in the log)"
        return (
            f"{head}: set {self.param} {self.old_value:.4g} -> {self.new_value:.4g}"
            f" ({how}; k includes any error of the air density)"
        )


def params_of(messages: Mapping[str, Mapping[str, np.ndarray]], sysid: int, compid: int):
    """The last value of each parameter a vehicle reported in PARAM_VALUE (name -> float)."""
    pv = messages.get("PARAM_VALUE")
    if pv is None:
        return {}
    sel = (pv["sysid"] == sysid) & (pv["compid"] == compid)
    return dict(zip(pv["param_id"][sel].tolist(), pv["param_value"][sel].tolist(), strict=True))


def vehicle_params(messages: Mapping[str, Mapping[str, np.ndarray]]):
    """Every sender's parameters: ``{(sysid, compid): {name: value}}`` (see :func:`params_of`)."""
    pv = messages.get("PARAM_VALUE")
    if pv is None:
        return {}
    keys = set(zip(pv["sysid"].tolist(), pv["compid"].tolist(), strict=True))
    return {key: params_of(messages, *key) for key in keys}


def airspeed_calibration(
    d: Derived, params: Mapping[str, float] | None = None
) -> AirspeedCalibration | None:
    """The calibration of one vehicle's table, or None without a filter estimate of the scale.

    The scale and its sigma are those of the last row with both finite (the smoothed or the
    causal estimate at the end: every sample of the flight has informed it).
    """
    k, sk = d.wind_estimate.airspeed_scale, d.wind_estimate.airspeed_scale_sigma
    ok = np.flatnonzero(np.isfinite(k) & np.isfinite(sk))
    if not len(ok):
        return None
    kk, ss = float(k[ok[-1]]), float(sk[ok[-1]])
    well = ss <= MAX_SCALE_SIGMA
    change = well and abs(kk - 1.0) > 2.0 * ss
    ap = d.vehicle.autopilot
    param = (
        "ARSPD_RATIO"
        if ap == AUTOPILOT_ARDUPILOT
        else "ASPD_SCALE_1"
        if ap == AUTOPILOT_PX4
        else None
    )
    params = params or {}
    if param == "ASPD_SCALE_1" and param not in params and "ASPD_SCALE" in params:
        param = "ASPD_SCALE"  # PX4 before 1.13: one airspeed sensor, one scale
    old = None if param is None else params.get(param)
    new = None
    if change and old is not None:
        new = old * kk * kk if param == "ARSPD_RATIO" else old * kk
    return AirspeedCalibration(kk, ss, well, change, param, old, new)
