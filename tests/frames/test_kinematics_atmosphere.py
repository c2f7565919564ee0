"""Transport theorem against finite differences; ISA and the airspeed kinds against tables."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mavframes import frames as fr
from mavframes.frames import atmosphere as atm


def test_transport_theorem_against_finite_differences():
    rng = np.random.default_rng(3)
    omega_body = np.array([0.4, -0.2, 0.7])  # constant body rates [rad/s]
    A0 = Rotation.from_euler("ZYX", [0.3, 0.2, -0.1])  # R_ned_from_body at t = 0
    p0, v_ned = rng.normal(size=3), np.array([3.0, -1.0, 0.5])  # a point moving in NED

    def p_body(t: float) -> np.ndarray:
        # Body-fixed rates compose on the right: R_ned_from_body(t) = A0 * exp(omega t).
        R_ned_from_body = (A0 * Rotation.from_rotvec(omega_body * t)).as_matrix()
        return R_ned_from_body.T @ (p0 + v_ned * t)

    t, h = 1.3, 1e-6
    dp_dt_body = (p_body(t + h) - p_body(t - h)) / (2 * h)  # what an observer on the body sees
    R_ned_from_body = (A0 * Rotation.from_rotvec(omega_body * t)).as_matrix()
    inertial = fr.inertial_derivative(dp_dt_body, omega_body, p_body(t))
    # d/dt_i p is the NED velocity of the point, re-expressed in body axes.
    np.testing.assert_allclose(inertial, R_ned_from_body.T @ v_ned, atol=1e-7)
    # Without the omega x p term the answer is wrong by exactly that term.
    assert np.linalg.norm(dp_dt_body - R_ned_from_body.T @ v_ned) > 0.1


@pytest.mark.parametrize(
    "alt_m,p_pa,t_k,rho",
    # ISA table values (ICAO Doc 7488): pressure, temperature, density.
    [
        (0.0, 101325.0, 288.15, 1.2250),
        (1000.0, 89874.6, 281.65, 1.1117),
        (5000.0, 54019.9, 255.65, 0.73612),
        (11000.0, 22632.1, 216.65, 0.36392),
        (15000.0, 12044.6, 216.65, 0.19367),
    ],
)
def test_isa_against_the_standard_table(alt_m, p_pa, t_k, rho):
    p, t, r = atm.isa(alt_m)
    assert p == pytest.approx(p_pa, rel=2e-5)
    assert t == pytest.approx(t_k)
    assert r == pytest.approx(rho, rel=2e-4)
    assert atm.density(p, t) == pytest.approx(r)


def test_airspeed_kinds():
    # At ISA sea level all three airspeeds are the same.
    assert atm.tas_from_eas(25.0, atm.RHO0_KGPM3) == pytest.approx(25.0)
    assert atm.tas_from_cas(25.0, atm.P0_PA, atm.T0_K) == pytest.approx(25.0)
    # At 2000 m ISA, rho = 1.00649 kg/m^3: TAS = EAS sqrt(1.225 / 1.00649) = 1.10322 EAS.
    p, t, rho = atm.isa(2000.0)
    assert rho == pytest.approx(1.00649, rel=1e-4)
    assert atm.tas_from_eas(20.0, rho) == pytest.approx(20.0 * 1.10322, rel=1e-4)
    # At small-UAV speeds CAS and EAS differ by far less than 1 %.
    assert atm.tas_from_cas(20.0, p, t) == pytest.approx(atm.tas_from_eas(20.0, rho), rel=1e-3)
    # Round trips.
    assert atm.eas_from_tas(atm.tas_from_eas(17.0, rho), rho) == pytest.approx(17.0)
    assert atm.cas_from_tas(atm.tas_from_cas(33.0, p, t), p, t) == pytest.approx(33.0)
    assert np.isnan(atm.density(90000.0, 0.0))


def test_frames_import_neither_mavlink_nor_rerun():
    code = (
        "import sys, mavframes.frames, mavframes.tables; "
        "bad = [m for m in ('pymavlink', 'rerun') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
