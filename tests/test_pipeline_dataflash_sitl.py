"""ArduPlane SITL in a known wind, read from its DataFlash log, against the simulator's truth.

``ap_plane47_sitl_wind8_from270.BIN``: SITL's wind is 8 m/s from 270 deg, growing as the square
root of the height below 60 m (SIM_WIND_T 0), no turbulence. The truth is the log's own SIM
(attitude) and SIM2 (ground velocity) records and that wind (``SIM_TRUTH``); the pipeline's
answer uses what the aircraft knew: the AHRS attitude (ATT, XKQ), the EKF3 primary core's
velocity (XKF1) and wind (XKF2).

Where the two differ, the aircraft's estimates are the cause, and the tolerances follow from
them (measured here, and asserted, so that the budget itself is tested):

* the EKF's wind is off the truth by 0.7 m/s (median) and 0.9 m/s (95 %) in cruise, and by up
  to 5 m/s at take-off, before it converges; its ground velocity by 0.04 m/s (median);
* the AHRS attitude is off SIM's by 0.4 deg (median), 0.9 deg (99 %).

The air velocity error is then at most |wind error| + |velocity error|, so row by row
``|dV_a| <= |dw| + |dv_g|`` and the angle of the air velocity in the body frame moves by at most
``asin((|dw| + |dv_g|) / V_a)`` plus the attitude error, which bounds ``|d beta|`` (and
``|d alpha| cos(beta)``). A convention slip (a wrong core, degrees read as radians, wind toward
taken as from, a body axis swapped) breaks those bounds by degrees or metres per second. The
summary tolerances are the measured figures with about a third of margin.
"""

from __future__ import annotations

import numpy as np
import pytest

from mavframes import frames
from mavframes.ingest.resample import sample_interp
from mavframes.pipeline import read_log
from mavframes.tables import WIND_SOURCES

from support.dataflash import shared_bin
from support.shared import PLANE47_WIND_BIN

MIN_TRUE_AIRSPEED_MPS = 15.0  # flying: the take-off run and roll-out left out
CRUISE_HEIGHT_M = 70.0  # above SIM_WIND_T_ALT (60 m): full wind, the EKF converged


@pytest.fixture(scope="module")
def sitl():
    flight = read_log(shared_bin(PLANE47_WIND_BIN))
    (d,) = flight.vehicles
    a, m = d.aligned, flight.source.messages
    truth = m["SIM_TRUTH"]
    t = a.t_boot_s
    v_true = sample_interp(truth["t_boot_s"], truth["v_ground_ned"], t, 0.1)
    w_true = sample_interp(truth["t_boot_s"], truth["wind_ned"], t, 0.1)
    R_true = frames.rot_body_from_ned(a.sim_roll, a.sim_pitch, a.sim_yaw)
    air_true = frames.air_data(R_true, v_true, w_true, MIN_TRUE_AIRSPEED_MPS)
    pos = m["GLOBAL_POSITION_INT"]
    height = sample_interp(pos["t_boot_s"], pos["alt_rel_m"], t, 1.0)
    flying = (air_true.airspeed > MIN_TRUE_AIRSPEED_MPS) & np.isfinite(d.alpha)
    R_err = np.einsum("nij,nkj->nik", d.R_body_from_ned, R_true)
    cos_err = np.clip((np.trace(R_err, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return {
        "d": d, "a": a, "w_true": w_true, "v_true": v_true, "true": air_true,
        "flying": flying, "cruise": flying & (height > CRUISE_HEIGHT_M),
        "att_err_deg": np.rad2deg(np.arccos(cos_err)),
    }  # fmt: skip


def test_the_wind_used_is_the_ekfs_and_near_the_truth(sitl):
    d, a, w_true, cruise = sitl["d"], sitl["a"], sitl["w_true"], sitl["cruise"]
    assert cruise.sum() > 10_000  # ~450 s of cruise at 25 Hz
    assert (d.wind_source == WIND_SOURCES.index("WIND_COV")).all()
    speed, from_deg = frames.meteo_from_wind_ned(np.median(d.wind_ned[cruise], axis=0))
    assert abs(speed - 8.0) < 0.7 and abs(frames.wrap_180_deg(from_deg - 270.0)) < 3.0
    err = np.linalg.norm((d.wind_ned - w_true)[cruise, :2], axis=1)
    assert np.median(err) < 1.0 and np.percentile(err, 95) < 1.2
    # the budget's other terms
    assert np.percentile(sitl["att_err_deg"][sitl["flying"]], 99) < 1.2
    dv = np.linalg.norm(a.v_ground_ned - sitl["v_true"], axis=1)[sitl["flying"]]
    assert np.median(dv) < 0.1


def test_alpha_beta_airspeed_within_the_error_budget_row_by_row(sitl):
    d, a, true, fly = sitl["d"], sitl["a"], sitl["true"], sitl["flying"]
    dw = np.linalg.norm(d.wind_ned - sitl["w_true"], axis=1)
    dv = np.linalg.norm(a.v_ground_ned - sitl["v_true"], axis=1)
    d_va = np.abs(d.airspeed_tas - true.airspeed)[fly]
    assert (d_va <= (dw + dv)[fly] + 1e-9).all()
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.rad2deg(np.arcsin(np.minimum((dw + dv) / true.airspeed, 1.0)))
    bound = (bound + sitl["att_err_deg"])[fly] + 0.05  # 0.05 deg: interpolation of the truth
    d_beta = np.abs(np.rad2deg(d.beta - true.beta))[fly]
    d_alpha = np.abs(np.rad2deg(d.alpha - true.alpha))[fly] * np.cos(true.beta[fly])
    assert (d_beta <= bound).all()
    assert (d_alpha <= bound).all()


def test_alpha_beta_airspeed_in_cruise(sitl):
    d, true, cruise = sitl["d"], sitl["true"], sitl["cruise"]
    d_alpha = np.abs(np.rad2deg(d.alpha - true.alpha))[cruise]
    d_beta = np.abs(np.rad2deg(d.beta - true.beta))[cruise]
    d_va = np.abs(d.airspeed_tas - true.airspeed)[cruise]
    # measured: alpha 0.15 / 1.26 deg, beta 0.82 / 1.49 deg, V_a 0.48 / 0.85 m/s (median / 95 %)
    assert np.median(d_alpha) < 0.3 and np.percentile(d_alpha, 95) < 1.7
    assert np.median(d_beta) < 1.1 and np.percentile(d_beta, 95) < 2.0
    assert np.median(d_va) < 0.65 and np.percentile(d_va, 95) < 1.15


def test_alpha_beta_agree_with_arduplanes_own(sitl):
    """ArduPilot's AOA record (AP_AHRS's alpha and beta from the same EKF wind and attitude)."""
    d, a, fly = sitl["d"], sitl["a"], sitl["flying"]
    d_alpha = np.abs(np.rad2deg(d.alpha - a.aoa_autopilot))[fly]
    d_beta = np.abs(np.rad2deg(d.beta - a.ssa_autopilot))[fly]
    assert np.median(d_alpha) < 0.05 and np.percentile(d_alpha, 95) < 0.4
    assert np.median(d_beta) < 0.05 and np.percentile(d_beta, 95) < 0.4
