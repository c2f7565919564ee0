"""Geodetic positions and the local NED tangent plane of a small-UAV flight.

Flat-earth (tangent-plane) conversions on the WGS-84 equatorial radius: good to centimetres over
the few kilometres of a small-UAV flight. Latitude and longitude in degrees, altitude and NED
positions in metres; the origin is ``(lat, lon, alt)``.
"""

from __future__ import annotations

import numpy as np

#: WGS-84 equatorial radius [m].
EARTH_RADIUS_M = 6_378_137.0


def _f(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


def local_ned_from_geodetic(
    lat_deg: np.ndarray, lon_deg: np.ndarray, alt_m: np.ndarray, origin: tuple[float, float, float]
) -> np.ndarray:
    """Flat-earth NED position [m] of lat/lon/alt relative to ``origin`` (lat, lon, alt).

    Tangent-plane approximation on the WGS-84 equatorial radius: good to centimetres over the
    few kilometres of a small-UAV flight.
    """
    lat0, lon0, alt0 = origin
    north = np.deg2rad(_f(lat_deg) - lat0) * EARTH_RADIUS_M
    east = np.deg2rad(_f(lon_deg) - lon0) * EARTH_RADIUS_M * np.cos(np.deg2rad(lat0))
    return np.stack([north, east, -(_f(alt_m) - alt0)], axis=-1)


def geodetic_from_local_ned(
    lat0_deg: np.ndarray, lon0_deg: np.ndarray, north_m: np.ndarray, east_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Latitude and longitude [deg] of points ``north_m`` / ``east_m`` from ``(lat0, lon0)``.

    The inverse of :func:`local_ned_from_geodetic` (same tangent plane), broadcast over arrays:
    e.g. where the tip of an arrow of a few hundred metres drawn at the aircraft lies.
    """
    lat0 = _f(lat0_deg)
    lat = lat0 + np.rad2deg(_f(north_m) / EARTH_RADIUS_M)
    lon = _f(lon0_deg) + np.rad2deg(_f(east_m) / (EARTH_RADIUS_M * np.cos(np.deg2rad(lat0))))
    return lat, lon
