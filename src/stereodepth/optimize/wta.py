"""Winner-take-all: each pixel takes the disparity of lowest cost, d(p) = argmin_d C(p, d).

Ties go to the smallest disparity. :func:`winners` computes, in the same single pass over the volume, what the
refinement stage needs besides the left winner: the second-best cost away from the winner (for the uniqueness
ratio) and the right view's winner d_R(x') = argmin_d C(x' + d, d) (for the left-right check), so that the right
disparity map comes from the same volume instead of a second run of the whole pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..cost.bits import minnum32
from ..cost.volume import CostVolume, nan_as_invalid
from .solution import Solution


@njit(parallel=True, cache=True)
def _argmin(data, d_min, out):
    h, w, n_disp = data.shape
    for y in prange(h):
        for x in range(w):
            c = data[y, x]
            best = c[0]
            k = 0
            for d in range(1, n_disp):
                if c[d] < best:
                    best = c[d]
                    k = d
            out[y, x] = k + d_min
    return out


@njit(cache=True, inline="always")
def _min_range(c, lo, hi):
    m = np.float32(np.inf)
    for d in range(lo, hi):
        m = min(m, np.float32(c[d]))
    return m


@njit(cache=True)
def row_winners(row, d_min, best_idx, best_cost, second_cost, right_idx, with_second=True):
    """Winners of one row (W, D) of a volume, written into the given 1-D outputs (see :class:`Winners`);
    ``second_cost`` is left untouched unless ``with_second``."""
    w, n_disp = row.shape
    for x in range(w):
        c = row[x]
        m = c[0]
        for d in range(1, n_disp):
            m = min(m, c[d])
        # the first lane that holds the minimum, as a min-reduction that vectorises (a scan that stops does not)
        k = np.int32(n_disp)
        for d in range(n_disp):
            k = min(k, np.int32(d) if c[d] == m else np.int32(n_disp))
        if k == n_disp:
            k = np.int32(0)  # a NaN minimum (c[0] NaN): no lane equals it
        best_idx[x] = k
        best_cost[x] = m
        if with_second:
            second_cost[x] = min(_min_range(c, 0, max(0, k - 1)), _min_range(c, min(n_disp, k + 2), n_disp))
    # Right pixel xr = x - d_min - i matches left pixel x at lane i. Visiting the left pixels in order visits each
    # right pixel's lanes in increasing i, so a strict < keeps the first minimum, as a scan down its diagonal
    # would; the lanes of one left pixel are consecutive right pixels, here stored backwards (r = w - 1 - xr) so
    # that they run forwards in memory and the loop vectorises.
    r_best = np.full(w, np.float32(np.inf), np.float32)
    r_idx = np.full(w, -1, np.int32)
    for x in range(w):
        i_lo = max(0, x - d_min - w + 1)
        i_hi = min(n_disp, x - d_min + 1)
        if i_hi <= i_lo:
            continue
        r0 = w - 1 - x + d_min + i_lo
        lanes = row[x, i_lo:i_hi]
        best = r_best[r0:r0 + i_hi - i_lo]
        idx = r_idx[r0:r0 + i_hi - i_lo]
        for j in range(i_hi - i_lo):
            v = np.float32(lanes[j])
            better = v < best[j]
            best[j] = minnum32(v, best[j])  # not ``v if better else best[j]``: a masked store (see cost.bits)
            idx[j] = np.int32(i_lo + j) if better else idx[j]
    for xr in range(w):
        right_idx[xr] = r_idx[w - 1 - xr]


@njit(parallel=True, cache=True)
def _winners(data, d_min, best_idx, best_cost, second_cost, right_idx):
    for y in prange(data.shape[0]):
        row_winners(data[y], d_min, best_idx[y], best_cost[y], second_cost[y], right_idx[y])


@dataclass
class Winners:
    """Per-pixel winners of a cost volume.

    Attributes:
        index: (H, W) int32 slice index of the left winner (disparity = d_min + index).
        cost: (H, W) float32 its cost.
        second: (H, W) float32 the lowest cost at least 2 slices away from the winner (inf if none); None when
            it was not computed (SGM skips it; :func:`winners` computes it).
        right_index: (H, W) int32 slice index of the right view's winner at each right pixel, -1 where no left
            pixel maps there.
    """

    index: np.ndarray
    cost: np.ndarray
    second: np.ndarray | None
    right_index: np.ndarray


def winners(volume: CostVolume) -> Winners:
    """Left winners, second-best costs and right-view winners of ``volume`` in one pass (a NaN cost counts as the
    invalid cost, see :func:`stereodepth.cost.volume.nan_as_invalid`)."""
    volume = nan_as_invalid(volume)
    h, w, _ = volume.shape
    idx = np.empty((h, w), np.int32)
    best = np.empty((h, w), np.float32)
    second = np.empty((h, w), np.float32)
    right = np.empty((h, w), np.int32)
    _winners(np.ascontiguousarray(volume.data), volume.d_min, idx, best, second, right)
    return Winners(idx, best, second, right)


def winner_take_all(volume: CostVolume, left: np.ndarray | None = None) -> Solution:
    """The per-pixel argmin of the volume, as float32 disparities; the volume is passed on for refinement.

    Ties go to the smallest disparity; a NaN cost counts as the volume's invalid cost (never preferred).

    Parameters:
        volume: the (H, W, D) matching-cost volume (lower = better); not modified.
        left: unused (every optimizer takes the reference image); default None.

    Returns:
        :class:`~stereodepth.optimize.Solution` with float32 integer disparities and the input ``volume``.

    References:
        D. Scharstein and R. Szeliski, "A taxonomy and evaluation of dense two-frame stereo correspondence
        algorithms", IJCV 47, 2002, doi:10.1023/A:1014573219977.
    """
    volume = nan_as_invalid(volume)
    h, w, _ = volume.shape
    out = np.empty((h, w), np.float32)
    _argmin(np.ascontiguousarray(volume.data), volume.d_min, out)
    return Solution(out, volume, None)
