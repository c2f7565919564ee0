"""Air density and the airspeed kinds: ISA atmosphere, EAS / CAS -> TAS.

Units: pressure [Pa], temperature [K], density [kg/m^3], altitude [m] (geopotential, above mean
sea level), speeds [m/s]. Functions broadcast over arrays; NaN in gives NaN out.

* TAS, true airspeed: the speed of the aircraft through the air mass, |V_g - V_w| of the wind
  triangle.
* EAS, equivalent airspeed: the speed at sea-level density with the same dynamic pressure,
  ``TAS = EAS sqrt(rho0 / rho)`` (what ArduPlane reports in VFR_HUD.airspeed).
* CAS, calibrated airspeed: from the pitot's impact pressure with the sea-level compressible
  relation (what PX4 reports). At small-UAV Mach numbers CAS and EAS differ by well under 1 %.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: ISA sea-level values and constants.
P0_PA = 101325.0
T0_K = 288.15
RHO0_KGPM3 = 1.225
LAPSE_K_PER_M = 0.0065
R_AIR = 287.05287  # specific gas constant of dry air [J/(kg K)]
G0 = 9.80665
GAMMA_AIR = 1.4
TROPOPAUSE_M = 11000.0
A0_MPS = float(np.sqrt(GAMMA_AIR * R_AIR * T0_K))  # speed of sound at sea level


def _f(x: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(x, dtype=np.float64)


def isa(alt_m: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """ISA pressure [Pa], temperature [K] and density [kg/m^3] at altitude [m] (up to 20 km).

    Troposphere with a lapse of 6.5 K/km to 11 km, isothermal (216.65 K) above.
    """
    h = _f(alt_m)
    t_trop = T0_K - LAPSE_K_PER_M * np.minimum(h, TROPOPAUSE_M)
    expo = G0 / (LAPSE_K_PER_M * R_AIR)
    p_trop = P0_PA * (t_trop / T0_K) ** expo
    with np.errstate(over="ignore", invalid="ignore"):
        p = np.where(
            h <= TROPOPAUSE_M,
            p_trop,
            p_trop * np.exp(-G0 * (h - TROPOPAUSE_M) / (R_AIR * t_trop)),
        )
    return p, t_trop, p / (R_AIR * t_trop)


def density(pressure_pa: ArrayLike, temperature_k: ArrayLike) -> NDArray[np.float64]:
    """Ideal-gas air density ``p / (R T)`` [kg/m^3]; NaN for non-positive temperature."""
    t = _f(temperature_k)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(t > 0, _f(pressure_pa) / (R_AIR * t), np.nan)


def tas_from_eas(eas_mps: ArrayLike, density_kgpm3: ArrayLike) -> NDArray[np.float64]:
    """True airspeed from equivalent airspeed: ``EAS sqrt(rho0 / rho)``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return _f(eas_mps) * np.sqrt(RHO0_KGPM3 / _f(density_kgpm3))


def eas_from_tas(tas_mps: ArrayLike, density_kgpm3: ArrayLike) -> NDArray[np.float64]:
    """Equivalent airspeed from true airspeed: ``TAS sqrt(rho / rho0)``."""
    with np.errstate(invalid="ignore"):
        return _f(tas_mps) * np.sqrt(_f(density_kgpm3) / RHO0_KGPM3)


def tas_from_cas(
    cas_mps: ArrayLike, pressure_pa: ArrayLike, temperature_k: ArrayLike
) -> NDArray[np.float64]:
    """True airspeed from calibrated airspeed (subsonic, compressible), static p and T.

    Impact pressure from CAS with the sea-level relation
    ``qc = p0 ((1 + 0.2 (CAS/a0)^2)^3.5 - 1)``, the Mach number from ``qc / p``, then
    ``TAS = M sqrt(gamma R T)``. A negative CAS (pitot noise) gives a negative TAS of the same
    relation's magnitude, so noise around zero stays noise around zero.
    """
    cas = _f(cas_mps)
    p, t = _f(pressure_pa), _f(temperature_k)
    qc = P0_PA * ((1.0 + 0.2 * (cas / A0_MPS) ** 2) ** 3.5 - 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mach = np.sqrt(5.0 * ((qc / p + 1.0) ** (2.0 / 7.0) - 1.0))
        return np.sign(cas) * mach * np.sqrt(GAMMA_AIR * R_AIR * t)


def cas_from_tas(
    tas_mps: ArrayLike, pressure_pa: ArrayLike, temperature_k: ArrayLike
) -> NDArray[np.float64]:
    """Calibrated airspeed from true airspeed: the inverse of :func:`tas_from_cas`."""
    tas = _f(tas_mps)
    p, t = _f(pressure_pa), _f(temperature_k)
    with np.errstate(invalid="ignore", divide="ignore"):
        mach = tas / np.sqrt(GAMMA_AIR * R_AIR * t)
        qc = p * ((1.0 + 0.2 * mach**2) ** 3.5 - 1.0)
        return np.sign(tas) * A0_MPS * np.sqrt(5.0 * ((qc / P0_PA + 1.0) ** (2.0 / 7.0) - 1.0))
