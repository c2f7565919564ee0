"""The whole replay pipeline against an independent flight-dynamics model: JSBSim's c172x.

JSBSim flies a plan of full turns in a wind it is given (``tests/support/jsbsim_flight.py``);
its own alpha, beta and true airspeed come from its aerodynamics, not from our frames. The
flight is encoded as an ArduPlane-like tlog (float32 attitude and velocities, EAS airspeed,
SCALED_PRESSURE) and read back through decode -> align -> derive.
"""

from __future__ import annotations

import numpy as np
import pytest

from mavframes import frames
from mavframes.pipeline import read_log
from mavframes.tables import WIND_SOURCES

from support.jsbsim_flight import standard_flight, write_tlog

BOOT_S = 120.0


@pytest.fixture(scope="module")
def flight():
    return standard_flight()


def _read(flight, tmp_path, with_wind: bool):
    path = tmp_path / f"jsbsim_{with_wind}.tlog"
    write_tlog(path, flight, with_wind=with_wind, boot_s=BOOT_S)
    (d,) = read_log(path).vehicles
    i = np.searchsorted(flight.t_s, d.aligned.t_boot_s - BOOT_S - 1e-9)
    assert np.allclose(flight.t_s[i], d.aligned.t_boot_s - BOOT_S, atol=1e-6)
    return d, i


def test_with_the_wind_message_the_angles_are_jsbsims(flight, tmp_path):
    d, i = _read(flight, tmp_path, with_wind=True)
    assert (d.wind_source == WIND_SOURCES.index("WIND")).all()
    # Float32 telemetry is all that separates us from JSBSim's own aerodynamic angles.
    assert np.max(np.rad2deg(np.abs(d.alpha - flight.alpha[i]))) < 1e-3
    assert np.max(np.rad2deg(np.abs(d.beta - flight.beta[i]))) < 1e-3
    assert np.max(np.abs(d.airspeed_tas - flight.tas_mps[i])) < 1e-3
    # EAS turned into TAS with SCALED_PRESSURE's density: JSBSim's TAS, to 0.01 %.
    assert np.max(np.abs(d.airspeed_reported_tas / flight.tas_mps[i] - 1.0)) < 1e-4


def test_without_a_wind_message_the_estimate_recovers_jsbsims_wind(flight, tmp_path):
    d, i = _read(flight, tmp_path, with_wind=False)
    src = {WIND_SOURCES[k] for k in np.unique(d.wind_source)}
    assert "WIND" not in src and "estimate" in src
    yaw = np.unwrap(flight.yaw[i])
    after_turn = np.abs(yaw - yaw[0]) >= 2 * np.pi
    after_turn[np.argmax(after_turn) :] = True
    assert after_turn.sum() > 1000
    est = d.wind_estimate.wind_ned[after_turn]
    truth = flight.wind_ned[i][after_turn]
    err = np.linalg.norm(est[:, :2] - truth[:, :2], axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.5  # m/s RMS, the requirement
    _, from_est = frames.meteo_from_wind_ned(est)
    _, from_true = frames.meteo_from_wind_ned(truth)
    assert np.sqrt(np.mean(frames.wrap_180_deg(from_est - from_true) ** 2)) < 5.0
    # With the estimated wind, the derived angles stay close to JSBSim's.
    da = np.rad2deg(np.abs(d.alpha - flight.alpha[i]))[after_turn]
    db = np.rad2deg(np.abs(d.beta - flight.beta[i]))[after_turn]
    assert np.percentile(da, 99) < 0.3 and np.percentile(db, 99) < 1.0
