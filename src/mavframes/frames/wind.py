"""Wind: the meteorological "from" angle, and the wind triangle V_g = V_a + V_w.

Conventions: ``wind_ned`` ``(..., 3)`` [m/s] is the velocity of the air mass over the ground in
NED, the direction the air moves **toward** (as in WIND_COV). ``from_deg`` is the meteorological
direction the wind blows **from**, degrees clockwise from true north (as in ArduPilot's WIND,
which sends it in -180..180; both ranges are accepted here, and [0, 360) is returned). Heading
psi, course chi and the flight-path angles gamma, gamma_a are radians.

:func:`wind_ned_from_meteo` and :func:`meteo_from_wind_ned` are the project's only conversion
between the two senses; everything else calls them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavframes.frames.angles import safe_asin, wrap_pi

#: Horizontal wind below this speed [m/s] has no direction: ``from_deg`` is NaN there.
CALM_WIND_MPS = 0.1


def _f(x: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(x, dtype=np.float64)


def wind_ned_from_meteo(
    speed_mps: ArrayLike, from_deg: ArrayLike, down_mps: ArrayLike = 0.0
) -> NDArray[np.float64]:
    """NED wind vector (toward) ``(..., 3)`` from horizontal speed, "from" direction and down speed.

    ``w_n = -speed cos(from)``, ``w_e = -speed sin(from)``, ``w_d = down_mps`` (positive when the
    air sinks). Wind from 270 deg (a westerly) at 10 m/s is (0, +10, 0): it blows toward the east.
    """
    d = np.deg2rad(_f(from_deg))
    s = _f(speed_mps)
    return np.stack(np.broadcast_arrays(-s * np.cos(d), -s * np.sin(d), _f(down_mps)), axis=-1)


def meteo_from_wind_ned(
    wind_ned: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Horizontal speed [m/s] and "from" direction [deg, 0..360) of a NED wind vector (toward).

    The direction is NaN where the horizontal speed is below :data:`CALM_WIND_MPS`.
    """
    w = _f(wind_ned)
    wn, we = w[..., 0], w[..., 1]
    speed = np.sqrt(wn * wn + we * we)
    # "from" is the toward direction turned by 180 deg: atan2(we, wn) in [-180, 180] + 180.
    from_deg = np.rad2deg(np.arctan2(we, wn)) + 180.0
    with np.errstate(invalid="ignore"):
        from_deg = np.where(from_deg >= 360.0, from_deg - 360.0, from_deg)
        from_deg = np.where(speed >= CALM_WIND_MPS, from_deg, np.nan)
    return speed, from_deg


def v_air_ned_along_heading(
    airspeed: ArrayLike, heading: ArrayLike, air_flight_path: ArrayLike
) -> NDArray[np.float64]:
    """Air velocity in NED of the textbook: V_a (cpsi cga, spsi cga, -sga) with ga = gamma_a.

    This assumes the horizontal air velocity points along the heading psi (sideslip and the
    sideways tilt of the air velocity in a banked turn neglected), as Beard & McLain do for the
    wind triangle.
    """
    va, psi, ga = _f(airspeed), _f(heading), _f(air_flight_path)
    cg = np.cos(ga)
    return np.stack(
        np.broadcast_arrays(va * np.cos(psi) * cg, va * np.sin(psi) * cg, -va * np.sin(ga)),
        axis=-1,
    )


def ground_from_air(
    airspeed: ArrayLike, heading: ArrayLike, air_flight_path: ArrayLike, wind_ned: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Wind triangle, forward: ground speed V_g [m/s], course chi and flight-path angle gamma [rad].

    From airspeed V_a, heading psi and air-mass-relative flight-path angle gamma_a, with
    ``V_g^n = V_a^n + V_w^n`` and ``V_a^n`` from :func:`v_air_ned_along_heading`. Course is in
    (-pi, pi] and NaN when the ground track has no horizontal speed.
    """
    vg_ned = v_air_ned_along_heading(airspeed, heading, air_flight_path) + _f(wind_ned)
    vg = np.linalg.norm(vg_ned, axis=-1)
    horiz = np.hypot(vg_ned[..., 0], vg_ned[..., 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        chi = np.where(horiz > 0, wrap_pi(np.arctan2(vg_ned[..., 1], vg_ned[..., 0])), np.nan)
        gamma = np.where(vg > 0, -safe_asin(vg_ned[..., 2] / vg), np.nan)
    return vg, chi, gamma


def solve_wind_triangle(
    airspeed: ArrayLike, course: ArrayLike, flight_path: ArrayLike, wind_ned: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The textbook's wind-triangle solution: V_g [m/s], heading psi and gamma_a [rad].

    Given airspeed V_a, the commanded course chi and flight-path angle gamma, and the wind:
    with the unit ground direction ``u = (cos chi cos gamma, sin chi cos gamma, -sin gamma)``,
    ``|V_g u - V_w| = V_a`` gives ``V_g = u.V_w + sqrt((u.V_w)^2 - |V_w|^2 + V_a^2)``; then
    ``gamma_a = asin((V_g sin gamma + w_d) / V_a)`` and the air velocity's horizontal direction
    gives psi (the heading, under the same along-heading assumption as
    :func:`v_air_ned_along_heading`). NaN where no triangle closes with a non-negative ground
    speed (the wind outruns the airspeed along that course).
    """
    va, chi, gam = _f(airspeed), _f(course), _f(flight_path)
    w = _f(wind_ned)
    u = np.stack(
        np.broadcast_arrays(np.cos(chi) * np.cos(gam), np.sin(chi) * np.cos(gam), -np.sin(gam)),
        axis=-1,
    )
    u_dot_w = np.sum(u * w, axis=-1)
    disc = u_dot_w**2 - np.sum(w * w, axis=-1) + va**2
    with np.errstate(invalid="ignore", divide="ignore"):
        vg = u_dot_w + np.sqrt(np.where(disc >= 0, disc, np.nan))
        vg = np.where(vg >= 0, vg, np.nan)  # a triangle flown backwards along the course is none
        va_ned = vg[..., None] * u - w
        gamma_a = safe_asin((vg * np.sin(gam) + w[..., 2]) / va)
        psi = wrap_pi(np.arctan2(va_ned[..., 1], va_ned[..., 0]))
    return vg, psi, np.where(np.isfinite(vg), gamma_a, np.nan)
