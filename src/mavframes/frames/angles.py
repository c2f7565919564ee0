"""Angle wrapping and the NaN-quiet helpers the rest of ``frames`` builds on.

Angles are radians unless a name ends in ``_deg``. Every function takes plain floats or arrays of
any shape and broadcasts; NaN in gives NaN out, silently.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

TWO_PI = 2.0 * np.pi


def wrap_pi(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap radians to the half-open interval (-pi, pi]."""
    a = np.asarray(angle, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return a - TWO_PI * np.ceil((a - np.pi) / TWO_PI)


def wrap_2pi(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap radians to [0, 2*pi)."""
    a = np.mod(np.asarray(angle, dtype=np.float64), TWO_PI)
    # np.mod of a tiny negative number rounds to exactly 2*pi; fold it back to 0.
    return np.where(a >= TWO_PI, 0.0, a)


def wrap_180_deg(angle_deg: ArrayLike) -> NDArray[np.float64]:
    """Wrap degrees to (-180, 180]."""
    a = np.asarray(angle_deg, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return a - 360.0 * np.ceil((a - 180.0) / 360.0)


def wrap_360_deg(angle_deg: ArrayLike) -> NDArray[np.float64]:
    """Wrap degrees to [0, 360)."""
    a = np.mod(np.asarray(angle_deg, dtype=np.float64), 360.0)
    return np.where(a >= 360.0, 0.0, a)


def atan2_half_open(y: ArrayLike, x: ArrayLike) -> NDArray[np.float64]:
    """``arctan2`` mapped to (-pi, pi]: the one value it can give outside, -pi, becomes +pi."""
    a = np.arctan2(y, x)
    return np.where(a == -np.pi, np.pi, a)


def safe_asin(x: ArrayLike) -> NDArray[np.float64]:
    """``arcsin`` with the argument clipped to [-1, 1] (rounding can overshoot); NaN stays NaN."""
    return np.arcsin(np.clip(np.asarray(x, dtype=np.float64), -1.0, 1.0))
