"""Formulas of the input registry: a quantity computed from one message's SI columns.

A :class:`~mavframes.ingest.inputs.Candidate` whose aligned quantity is not one of its message's
SI columns as they are names one of these. Each takes the message's SI columns (one vehicle,
all rows) and a :class:`FeedContext`, and returns one value per row in the column's frame and
unit, or None when the quantity cannot be had at all (then the next candidate is tried).

Pure NumPy on SI columns (no pymavlink).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mavframes.frames.geodetic import local_ned_from_geodetic
from mavframes.ingest.columns import Columns

#: Latitude and longitude both closer to 0 than this [deg] (about 1 km) mean no GPS fix.
NULL_ISLAND_DEG = 0.01


@dataclass
class FeedContext:
    """What a formula may need beyond its message, and what it records for ``Sources``.

    ``origin``: (lat [deg], lon [deg], alt [m AMSL]) of the local NED frame, given (live: the
    first fix of the boot) or None (then the formula picks it); ``origin_used``: the one a
    formula used.
    """

    origin: tuple[float, float, float] | None = None
    origin_used: tuple[float, float, float] | None = None


Formula = Callable[[Columns, FeedContext], "np.ndarray | None"]


def has_fix(gpi: Columns) -> np.ndarray:
    """Rows of GLOBAL_POSITION_INT SI columns with a position fix.

    Without one autopilots send (0, 0), or a few hundred degE7 from it (ArduPilot SITL before
    its EKF has an origin): within :data:`NULL_ISLAND_DEG` of (0, 0) is no fix.
    """
    return (np.abs(gpi["lat_deg"]) > NULL_ISLAND_DEG) | (np.abs(gpi["lon_deg"]) > NULL_ISLAND_DEG)


def local_origin(gpi: Columns | None) -> tuple[float, float, float] | None:
    """The local NED frame's origin from GLOBAL_POSITION_INT: (lat, lon, alt) of the first fix.

    The one place the origin is chosen (replay and live); None before any fix.
    """
    if gpi is None or len(gpi["t_unix_s"]) == 0:
        return None
    fixed = has_fix(gpi)
    if not fixed.any():
        return None
    k = int(np.argmax(fixed))
    return (float(gpi["lat_deg"][k]), float(gpi["lon_deg"][k]), float(gpi["alt_amsl_m"][k]))


def position_ned_from_fix(gpi: Columns, ctx: FeedContext) -> np.ndarray | None:
    """GLOBAL_POSITION_INT -> (n, 3) position [m] NED from the local origin; NaN without a fix.

    The origin is ``ctx.origin``, else the first fix (:func:`local_origin`); None without one.
    """
    origin = ctx.origin or local_origin(gpi)
    if origin is None:
        return None
    ctx.origin_used = origin
    ned = local_ned_from_geodetic(gpi["lat_deg"], gpi["lon_deg"], gpi["alt_amsl_m"], origin)
    ned[~has_fix(gpi)] = np.nan
    return ned


def where_fixed(field: str) -> Formula:
    """GLOBAL_POSITION_INT's ``field`` where it has a fix, NaN elsewhere (for maps)."""

    def formula(gpi: Columns, ctx: FeedContext) -> np.ndarray:
        return np.where(has_fix(gpi), gpi[field], np.nan)

    formula.__name__ = f"where_fixed_{field}"
    return formula
