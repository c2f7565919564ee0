"""Air data of Beard & McLain chapter 2 from attitude, ground velocity and wind.

Inputs: ``R_body_from_ned`` ``(..., 3, 3)`` (see :mod:`mavframes.frames.rotations`),
``v_ground_ned`` ``(..., 3)`` [m/s] the aircraft's velocity over the ground in NED, and
``wind_ned`` ``(..., 3)`` [m/s] the air mass's velocity over the ground in NED (toward).
Outputs are SI: m/s and radians. Body components are (x nose, y right wing, z belly):
``(u, v, w)`` ground velocity, ``(u_w, v_w, w_w)`` wind, ``(u_r, v_r, w_r)`` air-relative velocity.

Undefined quantities are NaN, never an exception or a guess, and the thresholds that decide it
are parameters:

* alpha, beta and gamma_a where the airspeed is below ``min_airspeed`` (default
  :data:`MIN_AIRSPEED_MPS`): a pitot on the bench reads noise, and angles of noise mean nothing;
* course where the horizontal ground speed is below ``min_groundspeed`` (default
  :data:`MIN_GROUNDSPEED_MPS`), and gamma where the 3D ground speed is below it;
* any NaN input gives NaN outputs, without NumPy warnings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavframes.frames.angles import atan2_half_open, safe_asin, wrap_pi

#: Default airspeed [m/s] below which alpha, beta and gamma_a are NaN: above the ~3 m/s of pitot
#: noise seen on a bench, below the stall speed of any fixed wing.
MIN_AIRSPEED_MPS = 5.0
#: Default ground speed [m/s] below which course (horizontal) and gamma (3D) are NaN: GPS
#: velocity noise of a few tenths of a m/s would make the angle meaningless.
MIN_GROUNDSPEED_MPS = 1.0


def _f(x: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(x, dtype=np.float64)


def ned_to_body(R_body_from_ned: ArrayLike, vec_ned: ArrayLike) -> NDArray[np.float64]:
    """Re-express NED vectors ``(..., 3)`` in body axes: ``R_body_from_ned @ vec_ned``."""
    return np.einsum("...ij,...j->...i", _f(R_body_from_ned), _f(vec_ned))


def body_to_ned(R_body_from_ned: ArrayLike, vec_body: ArrayLike) -> NDArray[np.float64]:
    """Re-express body vectors ``(..., 3)`` in NED: ``R_body_from_ned^T @ vec_body``."""
    return np.einsum("...ji,...j->...i", _f(R_body_from_ned), _f(vec_body))


def speed(vec: ArrayLike) -> NDArray[np.float64]:
    """Euclidean norm over the last axis (a speed from a velocity)."""
    v = _f(vec)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.sqrt(x * x + y * y + z * z)


def angle_of_attack(v_air_body: ArrayLike) -> NDArray[np.float64]:
    """alpha = atan2(w_r, u_r) [rad], without the airspeed threshold."""
    v = _f(v_air_body)
    return np.arctan2(v[..., 2], v[..., 0])


def sideslip(v_air_body: ArrayLike) -> NDArray[np.float64]:
    """beta = asin(v_r / V_a) [rad], without the airspeed threshold (NaN at V_a = 0)."""
    v = _f(v_air_body)
    with np.errstate(invalid="ignore", divide="ignore"):
        return safe_asin(v[..., 1] / speed(v))


def sideslip_atan2(v_air_body: ArrayLike) -> NDArray[np.float64]:
    """beta = atan2(v_r, sqrt(u_r^2 + w_r^2)) [rad]: the same angle as :func:`sideslip`."""
    v = _f(v_air_body)
    return np.arctan2(v[..., 1], np.hypot(v[..., 0], v[..., 2]))


def course(
    v_ground_ned: ArrayLike, min_groundspeed: float = MIN_GROUNDSPEED_MPS
) -> NDArray[np.float64]:
    """Course chi = atan2(v_e, v_n) [rad], (-pi, pi]; NaN below ``min_groundspeed`` horizontally."""
    v = _f(v_ground_ned)
    vn, ve = v[..., 0], v[..., 1]
    with np.errstate(invalid="ignore"):
        ok = vn * vn + ve * ve >= min_groundspeed * min_groundspeed
    return np.where(ok, atan2_half_open(ve, vn), np.nan)


def flight_path_angle(
    v_ned: ArrayLike, min_speed: float = MIN_GROUNDSPEED_MPS
) -> NDArray[np.float64]:
    """Flight-path angle ``-asin(v_d / |v|)`` [rad], climb positive; NaN below ``min_speed``.

    With the ground velocity this is gamma; with the air velocity in NED it is gamma_a.
    """
    v = _f(v_ned)
    return _flight_path(v[..., 2], speed(v), min_speed)


def _flight_path(v_d: NDArray[np.float64], s: NDArray[np.float64], min_speed: float):
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(s >= min_speed, -safe_asin(v_d / s), np.nan)


def crab_angle(course_rad: ArrayLike, heading: ArrayLike) -> NDArray[np.float64]:
    """Crab angle chi_c = chi - psi [rad], wrapped to (-pi, pi]."""
    return wrap_pi(_f(course_rad) - _f(heading))


@dataclass(frozen=True)
class AirData:
    """Body-axis velocities and air data of N samples (see the module docstring for frames)."""

    v_ground_body: NDArray[np.float64]  # (..., 3) (u, v, w) [m/s]
    wind_body: NDArray[np.float64]  # (..., 3) (u_w, v_w, w_w) [m/s]
    v_air_body: NDArray[np.float64]  # (..., 3) (u_r, v_r, w_r) [m/s]
    v_air_ned: NDArray[np.float64]  # (..., 3) V_g - V_w in NED [m/s]
    airspeed: NDArray[np.float64]  # (...) V_a = |V_g - V_w| [m/s]
    alpha: NDArray[np.float64]  # (...) [rad], NaN below min_airspeed
    beta: NDArray[np.float64]  # (...) [rad], NaN below min_airspeed
    air_flight_path: NDArray[np.float64]  # (...) gamma_a [rad], NaN below min_airspeed


def air_data(
    R_body_from_ned: ArrayLike,
    v_ground_ned: ArrayLike,
    wind_ned: ArrayLike,
    min_airspeed: float = MIN_AIRSPEED_MPS,
) -> AirData:
    """Ground, wind and air-relative velocity in body axes, V_a, alpha, beta and gamma_a.

    ``V_a^n = V_g^n - V_w^n``; ``(u_r, v_r, w_r) = R_body_from_ned V_a^n``;
    ``alpha = atan2(w_r, u_r)``; ``beta = asin(v_r / V_a)``; gamma_a the flight-path angle of
    ``V_a^n``. alpha, beta and gamma_a are NaN where ``V_a < min_airspeed`` or any input is NaN.
    """
    R = _f(R_body_from_ned)
    w_ned = _f(wind_ned)
    va_ned = _f(v_ground_ned) - w_ned
    va_b = ned_to_body(R, va_ned)
    w_b = ned_to_body(R, w_ned)
    va = speed(va_b)  # a rotation keeps lengths: this is also |va_ned|
    with np.errstate(invalid="ignore", divide="ignore"):
        fast = va >= min_airspeed
        alpha = np.where(fast, np.arctan2(va_b[..., 2], va_b[..., 0]), np.nan)
        beta = np.where(fast, safe_asin(va_b[..., 1] / va), np.nan)
    gamma_a = _flight_path(va_ned[..., 2], va, min_airspeed)
    return AirData(va_b + w_b, w_b, va_b, va_ned, va, alpha, beta, gamma_a)
