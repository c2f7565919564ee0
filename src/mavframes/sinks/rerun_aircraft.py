"""The aircraft drawn in the body frame: the "Project Aircraft" of Beard & McLain chapter 2.

A fuselage (pyramid nose, tapering tail cone), a wing, a horizontal tail and a vertical fin,
as a :class:`rerun.Mesh3D` in **body axes**: x out the nose, y out the right wing, z out the
belly, so the fin points to **-z**. The right wing is green and the left one red (the
navigation-light colours), so the sense of y reads at a glance.

The geometry is given for a wingspan of 1 and scaled by ``span_m`` [m]; the centre of mass is
the body origin. Faces are flat-shaded (each triangle has its own three vertices and normal)
and rendered double-sided (the wing and tail surfaces are thin plates).
"""

from __future__ import annotations

import numpy as np
import rerun as rr
from numpy.typing import NDArray

#: Colours (RGB) of the parts.
FUSELAGE_RGB = (190, 195, 210)
NOSE_RGB = (120, 130, 150)
RIGHT_WING_RGB = (70, 190, 110)  # starboard: green
LEFT_WING_RGB = (215, 80, 80)  # port: red
TAILPLANE_RGB = (170, 175, 190)
FIN_RGB = (240, 170, 60)

# Body-axis coordinates for a unit wingspan (x nose, y right wing, z belly).
_NOSE = (0.42, 0.0, 0.0)
_SECTION_X = 0.16  # the fuselage's widest cross-section
_HALF_W = 0.055  # half width of that section
_HALF_H = 0.06  # half height of that section
_TAIL = (-0.72, 0.0, -0.01)
_ROOT_LE, _ROOT_TE = 0.06, -0.14  # wing chord at the root [x]
_TIP_LE, _TIP_TE = 0.02, -0.08  # wing chord at the tip [x]
_TAIL_LE, _TAIL_TE = -0.56, -0.70  # tailplane chord [x]
_TAIL_HALF_SPAN = 0.17
_FIN_TOP_LE, _FIN_TOP_TE = -0.64, -0.72  # fin chord at its top [x]
_FIN_HEIGHT = 0.17  # toward -z (up)


def _triangles() -> tuple[list[tuple[tuple[float, float, float], ...]], list[tuple[int, int, int]]]:
    """The triangles (three body-axis vertices each) and their colours, unit wingspan."""
    s = _SECTION_X
    tl = (s, -_HALF_W, -_HALF_H)  # top left (left = -y, top = -z)
    tr = (s, _HALF_W, -_HALF_H)
    br = (s, _HALF_W, _HALF_H)
    bl = (s, -_HALF_W, _HALF_H)
    ring = (tl, tr, br, bl)
    tris: list[tuple[tuple[float, float, float], ...]] = []
    cols: list[tuple[int, int, int]] = []
    for a, b in zip(ring, ring[1:] + ring[:1], strict=True):
        tris.append((_NOSE, a, b))
        cols.append(NOSE_RGB)
        tris.append((_TAIL, b, a))
        cols.append(FUSELAGE_RGB)
    for side, rgb in ((1.0, RIGHT_WING_RGB), (-1.0, LEFT_WING_RGB)):
        root_le, root_te = (_ROOT_LE, 0.0, 0.0), (_ROOT_TE, 0.0, 0.0)
        tip_le, tip_te = (_TIP_LE, 0.5 * side, 0.0), (_TIP_TE, 0.5 * side, 0.0)
        tris += [(root_le, tip_le, tip_te), (root_le, tip_te, root_te)]
        cols += [rgb, rgb]
        t_le, t_te = (_TAIL_LE, 0.0, 0.0), (_TAIL_TE, 0.0, 0.0)
        tt_le = (_TAIL_LE + 0.03, _TAIL_HALF_SPAN * side, 0.0)
        tt_te = (_TAIL_TE, _TAIL_HALF_SPAN * side, 0.0)
        tris += [(t_le, tt_le, tt_te), (t_le, tt_te, t_te)]
        cols += [TAILPLANE_RGB, TAILPLANE_RGB]
    f_le, f_te = (_TAIL_LE, 0.0, 0.0), (_TAIL_TE, 0.0, 0.0)
    f_top_le, f_top_te = (_FIN_TOP_LE, 0.0, -_FIN_HEIGHT), (_FIN_TOP_TE, 0.0, -_FIN_HEIGHT)
    tris += [(f_le, f_top_le, f_top_te), (f_le, f_top_te, f_te)]
    cols += [FIN_RGB, FIN_RGB]
    return tris, cols


def aircraft_geometry(
    span_m: float = 1.0,
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.uint8]]:
    """Flat-shaded triangle soup of the aircraft in body axes.

    Parameters
    ----------
    span_m
        Wingspan [m]; every length scales with it.

    Returns
    -------
    vertex_positions : (3T, 3) float32
        Body-axis vertices [m], three per triangle (x nose, y right wing, z belly).
    vertex_normals : (3T, 3) float32
        Unit normal of each vertex's triangle.
    vertex_colors : (3T, 3) uint8
        RGB of each vertex's part.
    """
    tris, cols = _triangles()
    v = np.asarray(tris, dtype=np.float64) * float(span_m)  # (T, 3, 3)
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    normals = np.repeat(n[:, None, :], 3, axis=1)
    colors = np.repeat(np.asarray(cols, dtype=np.uint8)[:, None, :], 3, axis=1)
    return (
        v.reshape(-1, 3).astype(np.float32),
        normals.reshape(-1, 3).astype(np.float32),
        colors.reshape(-1, 3),
    )


def aircraft_mesh(span_m: float = 1.0) -> rr.Mesh3D:
    """The aircraft as a double-sided :class:`rerun.Mesh3D` in body axes, wingspan ``span_m``."""
    positions, normals, colors = aircraft_geometry(span_m)
    return rr.Mesh3D(
        vertex_positions=positions,
        vertex_normals=normals,
        vertex_colors=colors,
        face_rendering=rr.components.MeshFaceRendering.DoubleSided,
    )
