"""ISA and the airspeed kinds against tables."""

from __future__ import annotations

import numpy as np
import pytest

from mavframes.frames import atmosphere as atm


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
