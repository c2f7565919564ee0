"""Resampling one clock's samples at another's times: what alignment does to every input.

Linear between the two neighbours when both lie within the staleness limit, else the one
neighbour that does is held, else NaN. Source times must be sorted ascending.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class InterpPlan:
    """Where and how a destination grid reads a sorted source grid (see :func:`sample_interp`).

    Computed once per source and applied to each of its columns (:meth:`apply`).
    """

    m: int  # destination rows
    left: np.ndarray  # (m,) index of the left neighbour
    right: np.ndarray  # (m,) index of the right neighbour
    w: np.ndarray  # (m,) weight of the right neighbour where both are fresh, else 0
    both: np.ndarray  # (m,) both neighbours within the staleness limit: interpolate
    only_l: np.ndarray  # (m,) only the left one: hold it
    only_r: np.ndarray  # (m,) only the right one: hold it

    @classmethod
    def make(cls, t_src: np.ndarray, t_dst: np.ndarray, stale_s: float) -> InterpPlan:
        n, m = len(t_src), len(t_dst)
        if n == 0:
            none = np.zeros(m, bool)
            idx = np.zeros(m, np.intp)
            return cls(m, idx, idx, np.zeros(m), none, none, none)
        j = np.searchsorted(t_src, t_dst, side="right")
        left, right = np.maximum(j - 1, 0), np.minimum(j, n - 1)  # (np.clip: slow when small)
        with np.errstate(invalid="ignore"):
            ok_l = (j >= 1) & (t_dst - t_src[left] <= stale_s)
            ok_r = (j < n) & (t_src[right] - t_dst <= stale_s)
        both = ok_l & ok_r
        span = t_src[right] - t_src[left]
        w = np.zeros(m)
        np.divide(t_dst - t_src[left], span, out=w, where=both & (span > 0))
        return cls(m, left, right, w, both, ok_l & ~ok_r, ok_r & ~ok_l)

    def apply(self, values: np.ndarray) -> np.ndarray:
        """``values`` ``(n,)`` or ``(n, k)`` of the source rows, at the destination rows."""
        values = np.asarray(values, dtype=np.float64)
        out = np.full((self.m,) + values.shape[1:], np.nan)
        if self.both.any():
            w = self.w.reshape((self.m,) + (1,) * (values.ndim - 1))
            vl, vr = values[self.left], values[self.right]
            # An exact hit takes the sample itself, so a NaN neighbour does not poison it.
            interp = np.where(w == 0.0, vl, vl * (1.0 - w) + vr * w)
            out[self.both] = interp[self.both]
        out[self.only_l] = values[self.left[self.only_l]]
        out[self.only_r] = values[self.right[self.only_r]]
        return out


def sample_interp(
    t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray, stale_s: float
) -> np.ndarray:
    """Resampling: linear between neighbours within ``stale_s``, else hold, else NaN.

    ``t_src`` must be sorted ascending; ``values`` is ``(n,)`` or ``(n, k)``. A destination time
    whose neighbours on both sides are within ``stale_s`` is interpolated; one with a single
    neighbour that near takes that neighbour's value; one with neither is NaN.
    """
    return InterpPlan.make(t_src, t_dst, stale_s).apply(values)
