"""The stability and wind frames of Beard & McLain chapter 2.

Passive matrices, ``(..., 3, 3)``, angles in radians (broadcasting):

* stability ``s``: body is reached from ``s`` by a right-handed rotation alpha about ``j^s``,
  ``p_body = R_body_from_stab(alpha) @ p_stab``;
* wind ``w``: reached from ``s`` by a right-handed rotation beta about ``k^s``,
  ``p_wind = R_wind_from_stab(beta) @ p_stab``; ``i^w`` points along the air-relative velocity,
  so ``v_air_body = R_body_from_wind(alpha, beta) @ (V_a, 0, 0)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavframes.frames.rotations import _f, _matrix, rot_v2_from_v1, transpose


def rot_body_from_stab(alpha: ArrayLike) -> NDArray[np.float64]:
    """R_s^b(alpha) = [[ca, 0, -sa], [0, 1, 0], [sa, 0, ca]] for angle of attack ``alpha`` [rad]."""
    return rot_v2_from_v1(alpha)  # the same elementary right-handed rotation about y


def rot_wind_from_stab(beta: ArrayLike) -> NDArray[np.float64]:
    """R_s^w(beta) = [[cb, sb, 0], [-sb, cb, 0], [0, 0, 1]] for sideslip ``beta`` [rad]."""
    c, s = np.cos(_f(beta)), np.sin(_f(beta))
    z, o = np.zeros_like(c), np.ones_like(c)
    return _matrix([[c, s, z], [-s, c, z], [z, z, o]])


def rot_wind_from_body(alpha: ArrayLike, beta: ArrayLike) -> NDArray[np.float64]:
    """R_b^w(alpha, beta) = R_s^w(beta) R_b^s(alpha), in closed form."""
    ca, sa = np.cos(_f(alpha)), np.sin(_f(alpha))
    cb, sb = np.cos(_f(beta)), np.sin(_f(beta))
    z = np.zeros_like(ca * cb)
    return _matrix([[cb * ca, sb, cb * sa], [-sb * ca, cb, -sb * sa], [-sa, z, ca]])


def rot_body_from_wind(alpha: ArrayLike, beta: ArrayLike) -> NDArray[np.float64]:
    """R_w^b(alpha, beta) = (R_b^w)^T: wind-frame components to body components."""
    return transpose(rot_wind_from_body(alpha, beta))
