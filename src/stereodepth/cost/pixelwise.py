"""Pixelwise matching costs (Scharstein & Szeliski 2002, sec. 3.1), summed over colour channels c:

- absolute difference  AD(x, y, d)  = sum_c |L_c(x, y) - R_c(x - d, y)|
- squared difference   SD(x, y, d)  = sum_c (L_c(x, y) - R_c(x - d, y))^2
- truncated AD         TAD(x, y, d) = sum_c min(|L_c(x, y) - R_c(x - d, y)|, T)
- Birchfield-Tomasi    BT(x, y, d)  = sum_c min(dBT_LR, dBT_RL)  (Birchfield & Tomasi, TPAMI 1998), where
  dBT_LR = max(0, L(x) - R_max, R_min - L(x)) with R_min / R_max the extremes of the linearly interpolated right
  signal on [x - d - 1/2, x - d + 1/2], and dBT_RL symmetrically; insensitive to image sampling.

Intensities are on the 8-bit scale. Disparities whose right pixel leaves the image cost ``invalid_cost``: the
largest value the cost can take (255 per channel for AD and BT, 255^2 for SD, T for TAD).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..errors import InvalidInputError
from ..images import as_channels, validate_disparity_range, validate_pair
from .out_of_view import fill_out_of_view, in_view
from .volume import CostVolume, check_budget

_AD, _SD, _TAD, _BT = 0, 1, 2, 3


@njit(cache=True, inline="always")
def _bt_one(lv, lm, lp, rv, rm, rp):
    # interval of the interpolated signal around each sample: [min(v, (v+neighbour)/2), max(...)]
    r_lo = min(rv, min(0.5 * (rv + rm), 0.5 * (rv + rp)))
    r_hi = max(rv, max(0.5 * (rv + rm), 0.5 * (rv + rp)))
    l_lo = min(lv, min(0.5 * (lv + lm), 0.5 * (lv + lp)))
    l_hi = max(lv, max(0.5 * (lv + lm), 0.5 * (lv + lp)))
    d_lr = max(0.0, max(lv - r_hi, r_lo - lv))
    d_rl = max(0.0, max(rv - l_hi, l_lo - rv))
    return min(d_lr, d_rl)


@njit(parallel=True, cache=True)
def _pixelwise(left, right, d_min, n_disp, kind, trunc, out):
    # the cells in view; fill_out_of_view writes the others
    h, w, n_ch = left.shape
    for y in prange(h):
        for x in range(w):
            lo, hi = in_view(x, w, d_min, n_disp)
            for i in range(lo, hi):
                xr = x - d_min - i
                s = 0.0
                for c in range(n_ch):
                    lv = left[y, x, c]
                    rv = right[y, xr, c]
                    if kind == _AD:
                        s += abs(lv - rv)
                    elif kind == _SD:
                        s += (lv - rv) * (lv - rv)
                    elif kind == _TAD:
                        s += min(abs(lv - rv), trunc)
                    else:
                        s += _bt_one(lv, left[y, max(x - 1, 0), c], left[y, min(x + 1, w - 1), c],
                                     rv, right[y, max(xr - 1, 0), c], right[y, min(xr + 1, w - 1), c])
                out[y, x, i] = s


def _volume(left, right, max_disparity, min_disparity, kind, trunc, invalid_per_channel, memory_budget):
    validate_pair(left, right)
    max_disparity, min_disparity = validate_disparity_range(max_disparity, min_disparity, left.shape[1])
    lc, rc = as_channels(left), as_channels(right)
    h, w, n_ch = lc.shape
    n_disp = max_disparity - min_disparity + 1
    check_budget(h, w, n_disp, 4, 1.0, memory_budget)
    invalid = float(invalid_per_channel * n_ch)
    out = np.empty((h, w, n_disp), np.float32)
    _pixelwise(lc, rc, min_disparity, n_disp, kind, float(trunc), out)
    fill_out_of_view(out, min_disparity, np.float32(invalid))
    return CostVolume(out, min_disparity, invalid)


def absolute_difference(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0,
                        *, memory_budget: int | None = None) -> CostVolume:
    """AD(x, y, d) = sum_c |L_c(x, y) - R_c(x - d, y)|, float32.

    Parameters:
        left, right: the rectified pair, same shape, gray or colour, on the 8-bit scale (see
            :mod:`stereodepth.images`); left is the reference.
        max_disparity, min_disparity: the inclusive integer disparity range searched, px; ``min_disparity`` default 0.
        memory_budget: bytes the volume and its working copies may take (default 4 GiB); checked before allocating.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` (H, W, D), in 8-bit intensity levels.

    Raises:
        InvalidInputError: a bad pair, disparity range or parameter value.
        MemoryBudgetError: the volume would exceed ``memory_budget``.

    References:
        D. Scharstein and R. Szeliski, "A taxonomy and evaluation of dense two-frame stereo correspondence
        algorithms", IJCV 47, 2002, doi:10.1023/A:1014573219977.
    """
    return _volume(left, right, max_disparity, min_disparity, _AD, 0.0, 255.0, memory_budget)


def squared_difference(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0,
                       *, memory_budget: int | None = None) -> CostVolume:
    """SD(x, y, d) = sum_c (L_c(x, y) - R_c(x - d, y))^2, float32.

    Parameters, Raises, References: as :func:`absolute_difference`.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` (H, W, D), in squared 8-bit levels.
    """
    return _volume(left, right, max_disparity, min_disparity, _SD, 0.0, 255.0**2, memory_budget)


def truncated_absolute_difference(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0,
                                  *, truncation: float = 20.0, memory_budget: int | None = None) -> CostVolume:
    """TAD(x, y, d) = sum_c min(|L_c(x, y) - R_c(x - d, y)|, T) with T = ``truncation`` gray levels.

    Parameters:
        truncation: T, the cap on each channel's absolute difference, in 8-bit intensity levels, > 0. Default 20.
        left, right, max_disparity, min_disparity, memory_budget: as in :func:`absolute_difference`.

    Returns, Raises, References: as :func:`absolute_difference`.
    """
    if not truncation > 0:
        raise InvalidInputError(f"truncation must be > 0, got {truncation}")
    return _volume(left, right, max_disparity, min_disparity, _TAD, truncation, truncation, memory_budget)


def birchfield_tomasi(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0,
                      *, memory_budget: int | None = None) -> CostVolume:
    """Symmetric Birchfield-Tomasi dissimilarity, summed over channels, float32.

    Parameters, Returns, Raises: as :func:`absolute_difference`.

    References:
        S. Birchfield and C. Tomasi, "A pixel dissimilarity measure that is insensitive to image sampling",
        IEEE TPAMI 20(4), 1998.
    """
    return _volume(left, right, max_disparity, min_disparity, _BT, 0.0, 255.0, memory_budget)
