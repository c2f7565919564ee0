"""Rotations of Beard & McLain chapter 2: the frame chain NED -> v1 -> v2 -> body.

Conventions, stated once for the whole module:

* Every matrix is **passive**: it re-expresses a fixed vector in another frame,
  ``p_body = R_body_from_ned @ p_ned``. Names read right to left so neighbours cancel:
  ``R_body_from_ned = R_body_from_v2 @ R_v2_from_v1 @ R_v1_from_ned``.
* The elementary rotations are right-handed: yaw psi about ``k^v``, pitch theta about ``j^v1``,
  roll phi about ``i^v2`` (the 3-2-1, "ZYX intrinsic" sequence MAVLink's ATTITUDE uses).
* Quaternions are ``q_wxyz = (w, x, y, z)``, scalar first, as MAVLink sends them in
  ATTITUDE_QUATERNION: the attitude that rotates body axes onto NED, so the active matrix of
  ``q_wxyz`` is ``R_ned_from_body`` and ``R_body_from_ned`` is its transpose. Returned quaternions
  are unit length with ``w >= 0``.
* Matrices have shape ``(..., 3, 3)``; angles broadcast; everything is radians.
* Euler angles are singular at theta = +-90 deg (gimbal lock). There roll and yaw are not
  separately defined: :func:`euler_from_rot_body_from_ned` and :func:`euler_from_quat` return
  NaN for both (pitch is still exact). Matrices and quaternions are valid everywhere, so code
  that must work there goes through them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavframes.frames.angles import safe_asin, wrap_pi

#: Below this value of ``cos(theta)`` the Euler angles are treated as gimbal-locked (|theta| within
#: about 0.00006 deg of 90 deg), where roll and yaw are returned as NaN.
GIMBAL_LOCK_COS = 1e-6


def _f(x: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(x, dtype=np.float64)


def _matrix(rows: list[list[NDArray[np.float64]]]) -> NDArray[np.float64]:
    """Assemble nine broadcastable arrays into a ``(..., 3, 3)`` matrix."""
    shape = np.broadcast_shapes(*[np.shape(e) for row in rows for e in row])
    out = np.empty(shape + (3, 3))
    for i, row in enumerate(rows):
        for j, e in enumerate(row):
            out[..., i, j] = e
    return out


def rot_v1_from_ned(psi: ArrayLike) -> NDArray[np.float64]:
    """R_v^v1(psi): right-handed passive rotation by yaw ``psi`` [rad] about ``k^v`` (down)."""
    c, s = np.cos(_f(psi)), np.sin(_f(psi))
    z, o = np.zeros_like(c), np.ones_like(c)
    return _matrix([[c, s, z], [-s, c, z], [z, z, o]])


def rot_v2_from_v1(theta: ArrayLike) -> NDArray[np.float64]:
    """R_v1^v2(theta): right-handed passive rotation by pitch ``theta`` [rad] about ``j^v1``."""
    c, s = np.cos(_f(theta)), np.sin(_f(theta))
    z, o = np.zeros_like(c), np.ones_like(c)
    return _matrix([[c, z, -s], [z, o, z], [s, z, c]])


def rot_body_from_v2(phi: ArrayLike) -> NDArray[np.float64]:
    """R_v2^b(phi): right-handed passive rotation by roll ``phi`` [rad] about ``i^v2``."""
    c, s = np.cos(_f(phi)), np.sin(_f(phi))
    z, o = np.zeros_like(c), np.ones_like(c)
    return _matrix([[o, z, z], [z, c, s], [z, -s, c]])


def rot_body_from_ned(phi: ArrayLike, theta: ArrayLike, psi: ArrayLike) -> NDArray[np.float64]:
    """R_v^b(phi, theta, psi), closed form: ``R_body_from_v2 @ R_v2_from_v1 @ R_v1_from_ned``.

    Parameters are roll, pitch, yaw [rad]; returns ``(..., 3, 3)`` taking NED components to body
    components (x out the nose, y out the right wing, z out the belly).
    """
    cf, sf = np.cos(_f(phi)), np.sin(_f(phi))
    ct, st = np.cos(_f(theta)), np.sin(_f(theta))
    cp, sp = np.cos(_f(psi)), np.sin(_f(psi))
    return _matrix(
        [
            [ct * cp, ct * sp, -st],
            [sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct],
            [cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct],
        ]
    )


def transpose(R: ArrayLike) -> NDArray[np.float64]:
    """Transpose of ``(..., 3, 3)`` matrices: the inverse of a rotation (``R_ned_from_body``)."""
    return np.swapaxes(_f(R), -1, -2)


def euler_from_rot_body_from_ned(
    R_body_from_ned: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Roll, pitch, yaw [rad] of a ``(..., 3, 3)`` R_body_from_ned.

    Roll and yaw lie in (-pi, pi], pitch in [-pi/2, pi/2]. At gimbal lock (``cos(theta)`` below
    :data:`GIMBAL_LOCK_COS`) roll and yaw are NaN: only their difference or sum is defined there.
    """
    R = _f(R_body_from_ned)
    cos_theta = np.hypot(R[..., 0, 0], R[..., 0, 1])
    locked = cos_theta < GIMBAL_LOCK_COS
    theta = safe_asin(-R[..., 0, 2])
    with np.errstate(invalid="ignore"):
        phi = np.where(locked, np.nan, wrap_pi(np.arctan2(R[..., 1, 2], R[..., 2, 2])))
        psi = np.where(locked, np.nan, wrap_pi(np.arctan2(R[..., 0, 1], R[..., 0, 0])))
    return phi, theta, psi


def rot_body_from_ned_from_quat(q_wxyz: ArrayLike) -> NDArray[np.float64]:
    """R_body_from_ned of a MAVLink attitude quaternion ``(..., 4)`` (w, x, y, z; body -> NED).

    The quaternion is normalised first; a zero or non-finite quaternion gives a NaN matrix.
    """
    q = _f(q_wxyz)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.linalg.norm(q, axis=-1, keepdims=True)
        q = np.where(n > 0, q / n, np.nan)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    # Active rotation of q (R_ned_from_body), written out transposed to give R_body_from_ned.
    return _matrix(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)],
            [2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)],
            [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_from_rot_body_from_ned(R_body_from_ned: ArrayLike) -> NDArray[np.float64]:
    """MAVLink attitude quaternion ``(..., 4)`` (w, x, y, z; body -> NED) of R_body_from_ned.

    Shepperd's method (the largest of the four candidate denominators), so it is accurate for
    every attitude including theta = +-90 deg. Result has unit norm and ``w >= 0``.
    """
    M = transpose(R_body_from_ned)  # R_ned_from_body, the active matrix of q
    m00, m11, m22 = M[..., 0, 0], M[..., 1, 1], M[..., 2, 2]
    trace = m00 + m11 + m22
    cand = np.stack([trace, m00, m11, m22], axis=-1)
    k = np.argmax(np.nan_to_num(cand, nan=-np.inf), axis=-1)
    q = np.empty(M.shape[:-2] + (4,))
    with np.errstate(invalid="ignore", divide="ignore"):
        # k == 0: w largest
        s0 = 2.0 * np.sqrt(np.maximum(1.0 + trace, 0.0))
        q0 = np.stack(
            [
                0.25 * s0,
                (M[..., 2, 1] - M[..., 1, 2]) / s0,
                (M[..., 0, 2] - M[..., 2, 0]) / s0,
                (M[..., 1, 0] - M[..., 0, 1]) / s0,
            ],
            axis=-1,
        )
        s1 = 2.0 * np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 0.0))
        q1 = np.stack(
            [
                (M[..., 2, 1] - M[..., 1, 2]) / s1,
                0.25 * s1,
                (M[..., 0, 1] + M[..., 1, 0]) / s1,
                (M[..., 0, 2] + M[..., 2, 0]) / s1,
            ],
            axis=-1,
        )
        s2 = 2.0 * np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 0.0))
        q2 = np.stack(
            [
                (M[..., 0, 2] - M[..., 2, 0]) / s2,
                (M[..., 0, 1] + M[..., 1, 0]) / s2,
                0.25 * s2,
                (M[..., 1, 2] + M[..., 2, 1]) / s2,
            ],
            axis=-1,
        )
        s3 = 2.0 * np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 0.0))
        q3 = np.stack(
            [
                (M[..., 1, 0] - M[..., 0, 1]) / s3,
                (M[..., 0, 2] + M[..., 2, 0]) / s3,
                (M[..., 1, 2] + M[..., 2, 1]) / s3,
                0.25 * s3,
            ],
            axis=-1,
        )
    kk = k[..., None]
    q = np.where(kk == 0, q0, np.where(kk == 1, q1, np.where(kk == 2, q2, q3)))
    return _canonical(q)


def _canonical(q: NDArray[np.float64]) -> NDArray[np.float64]:
    with np.errstate(invalid="ignore", divide="ignore"):
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quat_from_euler(phi: ArrayLike, theta: ArrayLike, psi: ArrayLike) -> NDArray[np.float64]:
    """MAVLink attitude quaternion ``(..., 4)`` (w, x, y, z; body -> NED) of roll, pitch, yaw [rad].

    It is ``q_z(psi) * q_y(theta) * q_x(phi)``, the quaternion form of :func:`rot_body_from_ned`.
    """
    hf, ht, hp = 0.5 * _f(phi), 0.5 * _f(theta), 0.5 * _f(psi)
    cf, sf = np.cos(hf), np.sin(hf)
    ct, st = np.cos(ht), np.sin(ht)
    cp, sp = np.cos(hp), np.sin(hp)
    w = cf * ct * cp + sf * st * sp
    x = sf * ct * cp - cf * st * sp
    y = cf * st * cp + sf * ct * sp
    z = cf * ct * sp - sf * st * cp
    return _canonical(np.stack(np.broadcast_arrays(w, x, y, z), axis=-1))


def euler_from_quat(
    q_wxyz: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Roll, pitch, yaw [rad] of a MAVLink attitude quaternion; NaN roll and yaw at gimbal lock."""
    return euler_from_rot_body_from_ned(rot_body_from_ned_from_quat(q_wxyz))
