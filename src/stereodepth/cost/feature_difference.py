"""Absolute differences of per-pixel feature vectors, the kernel shared by the rank and gradient costs.

For feature images ``F_L``, ``F_R`` of shape (H, W, K) the cost of left pixel (x, y) at disparity d is

    C(x, y, d) = min( sum_k |F_L(x, y, k) - F_R(x - d, y, k)|, T )

with T the truncation (``inf`` for none). Disparities whose right pixel leaves the image hold ``invalid_cost``,
the bound ``min(T, sum_k range_k)`` where ``range_k`` is the spread of feature k over both images: no real cost can
exceed it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .out_of_view import fill_out_of_view, in_view
from .volume import CostVolume, check_budget


@njit(cache=True, parallel=True)
def _feature_ad(fl, fr, d_min, n_disp, truncation):
    # the cells in view; fill_out_of_view writes the others (why the loop is
    # not shared: cost/out_of_view.py)
    h, w, k = fl.shape
    out = np.empty((h, w, n_disp), np.float32)
    for y in prange(h):
        for x in range(w):
            lo, hi = in_view(x, w, d_min, n_disp)
            for i in range(lo, hi):
                xr = x - (d_min + i)
                s = np.float32(0.0)
                for c in range(k):
                    s += abs(fl[y, x, c] - fr[y, xr, c])
                out[y, x, i] = min(s, truncation)
    return out


def feature_difference_volume(features_left: np.ndarray, features_right: np.ndarray, max_disparity: int,
                              min_disparity: int, *, truncation: float = math.inf,
                              memory_budget: int | None = None) -> CostVolume:
    """Cost volume of truncated summed absolute feature differences (inputs already validated).

    ``C(p, d) = min(sum_k |F_L,k(p) - F_R,k(p - d)|, truncation)``.

    Parameters:
        features_left, features_right: (H, W, K) or (H, W) feature maps of the two views.
        max_disparity, min_disparity: the inclusive integer disparity range, px.
        truncation: the cap on the summed difference, in the features' units, > 0 (``inf``: none). Default inf.
        memory_budget: bytes the volume may take (default 4 GiB); checked before allocating.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` (H, W, D).

    Raises:
        MemoryBudgetError: the volume would exceed ``memory_budget``.
    """
    fl = np.ascontiguousarray(features_left, dtype=np.float32)
    fr = np.ascontiguousarray(features_right, dtype=np.float32)
    if fl.ndim == 2:
        fl, fr = fl[:, :, None], fr[:, :, None]
    h, w, _ = fl.shape
    n_disp = max_disparity - min_disparity + 1
    check_budget(h, w, n_disp, 4, 1.0, memory_budget)
    both = np.concatenate([fl.reshape(-1, fl.shape[2]), fr.reshape(-1, fr.shape[2])])
    spread = float((both.max(axis=0) - both.min(axis=0)).astype(np.float64).sum())
    invalid = float(min(float(truncation), spread))
    data = _feature_ad(fl, fr, int(min_disparity), n_disp, np.float32(min(float(truncation), 3.0e38)))
    fill_out_of_view(data, int(min_disparity), np.float32(invalid))
    return CostVolume(data, int(min_disparity), invalid)
