"""Kinematics helpers: the transport theorem.

For a vector ``p`` expressed in a frame ``b`` that rotates with angular velocity ``omega``
relative to the inertial frame ``i`` (``omega_body``, rad/s, the body rates p, q, r of ATTITUDE
when ``b`` is the body frame), both ``p`` and ``omega`` in ``b`` components:

    d/dt_i p = d/dt_b p + omega_{b/i} x p
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def inertial_derivative(
    dp_dt_body: ArrayLike, omega_body: ArrayLike, p_body: ArrayLike
) -> NDArray[np.float64]:
    """Time derivative in the inertial frame, in body components ``(..., 3)``.

    ``dp_dt_body`` is the derivative of ``p``'s body components (what an observer riding the body
    sees); ``omega_body`` the body's angular velocity relative to inertial [rad/s].
    """
    return np.asarray(dp_dt_body, dtype=np.float64) + np.cross(
        np.asarray(omega_body, dtype=np.float64), np.asarray(p_body, dtype=np.float64)
    )
