"""Window-based matching costs over a (w x h) window W around each pixel, summed over colour channels:

- SAD(x, y, d) = sum_W |L(x', y') - R(x' - d, y')|
- SSD(x, y, d) = sum_W (L(x', y') - R(x' - d, y'))^2
- ZNCC: 1 - rho, with rho = sum_W (L - mu_L)(R - mu_R) / (N sigma_L sigma_R), the zero-mean normalised
  cross-correlation (Faugeras et al. 1993); rho is unchanged by any gain and offset of either image, so the cost is
  too. It lies in [0, 2]; textureless windows (sigma < eps) get cost 1 (no information).

All use O(1)-per-pixel box sums and means over the window clipped to the image (:mod:`stereodepth.filters`). Cells whose match leaves the image cost
``invalid_cost`` (the largest value: 255 N or 255^2 N per channel, 2 per channel for ZNCC).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..filters import box_mean, box_sum, check_window
from ..errors import InvalidInputError
from ..images import as_channels, validate_disparity_range, validate_pair
from .pixelwise import absolute_difference, squared_difference
from .volume import CostVolume, check_budget, valid_match_mask


def _window_sum(volume: CostVolume, window) -> CostVolume:
    win_w, win_h = check_window(window)
    out = box_sum(volume.data, (win_w, win_h))
    invalid = float(volume.invalid_cost) * win_w * win_h
    out[:, ~valid_match_mask(volume.shape[1], volume.d_min, volume.shape[2])] = invalid
    return CostVolume(out, volume.d_min, invalid)


def sum_of_absolute_differences(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0,
                                *, window: tuple[int, int] = (5, 5), memory_budget: int | None = None) -> CostVolume:
    """SAD over a (width, height) window, float32.

    Parameters:
        left, right: the rectified pair, same shape, gray or colour, on the 8-bit scale (see
            :mod:`stereodepth.images`); left is the reference.
        max_disparity, min_disparity: the inclusive integer disparity range searched, px; ``min_disparity`` default 0.
        window: (width, height) of the summing window, odd sides, px. Default (5, 5).
        memory_budget: bytes the volume and its working copies may take (default 4 GiB); checked before allocating.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` (H, W, D): sums of absolute differences over the window
        clipped to the image.

    Raises, References: as :func:`stereodepth.cost.pixelwise.absolute_difference`.
    """
    check_window(window)
    volume = absolute_difference(left, right, max_disparity, min_disparity, memory_budget=memory_budget)
    return _window_sum(volume, window)


def sum_of_squared_differences(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0,
                               *, window: tuple[int, int] = (5, 5), memory_budget: int | None = None) -> CostVolume:
    """SSD over a (width, height) window, float32.

    Parameters, Raises, References: as :func:`sum_of_absolute_differences`.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` (H, W, D): sums of squared differences over the window
        clipped to the image.
    """
    check_window(window)
    volume = squared_difference(left, right, max_disparity, min_disparity, memory_budget=memory_budget)
    return _window_sum(volume, window)


@njit(parallel=True, cache=True)
def _shifted_products(left, right, d_min, n_disp, out):
    h, w = left.shape
    for y in prange(h):
        for x in range(w):
            for i in range(n_disp):
                xr = min(max(x - d_min - i, 0), w - 1)
                out[y, x, i] = left[y, x] * right[y, xr]


@njit(parallel=True, cache=True)
def _shifted_stats(mean_r, var_r, d_min, n_disp, out_mean, out_var):
    h, w = mean_r.shape
    for y in prange(h):
        for x in range(w):
            for i in range(n_disp):
                xr = min(max(x - d_min - i, 0), w - 1)
                out_mean[y, x, i] = mean_r[y, xr]
                out_var[y, x, i] = var_r[y, xr]


def zncc(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0,
         *, window: tuple[int, int] = (5, 5), eps: float = 1e-3, memory_budget: int | None = None) -> CostVolume:
    """1 - ZNCC over a (width, height) window, summed over channels, float32 in [0, 2 C].

    Parameters:
        window: (width, height) of the correlation window, odd sides, px. Default (5, 5).
        eps: windows whose standard deviation product is at most ``eps`` (squared 8-bit levels) are textureless and
            cost 1. Default 1e-3.
        left, right, max_disparity, min_disparity, memory_budget: as in :func:`sum_of_absolute_differences`.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` (H, W, D), ``sum_c (1 - rho_c)`` in [0, 2 C].

    Raises:
        InvalidInputError: a bad pair, disparity range or parameter value.
        MemoryBudgetError: the volume would exceed ``memory_budget``.

    References:
        O. Faugeras et al., "Real time correlation-based stereo: algorithm, implementations and applications",
        INRIA research report 2013, 1993.
    """
    validate_pair(left, right)
    max_disparity, min_disparity = validate_disparity_range(max_disparity, min_disparity, left.shape[1])
    check_window(window)
    if not eps > 0:
        raise InvalidInputError(f"eps must be > 0, got {eps}")
    lc, rc = as_channels(left).astype(np.float64), as_channels(right).astype(np.float64)
    h, w, n_ch = lc.shape
    n_disp = max_disparity - min_disparity + 1
    check_budget(h, w, n_disp, 4, 4.0, memory_budget)
    total = np.zeros((h, w, n_disp), np.float32)
    for c in range(n_ch):
        lch = np.ascontiguousarray(lc[:, :, c] - lc[:, :, c].mean())
        rch = np.ascontiguousarray(rc[:, :, c] - rc[:, :, c].mean())
        mu_l = box_mean(lch, window).astype(np.float64)
        mu_r = box_mean(rch, window).astype(np.float64)
        var_l = np.maximum(box_mean(lch * lch, window) - mu_l * mu_l, 0)
        var_r = np.maximum(box_mean(rch * rch, window) - mu_r * mu_r, 0)
        prod = np.empty((h, w, n_disp), np.float32)
        _shifted_products(lch.astype(np.float32), rch.astype(np.float32), min_disparity, n_disp, prod)
        e_lr = box_mean(prod, window)
        # the box of L * R(x - d) needs R's window statistics at x - d: shift them too
        m_r = np.empty((h, w, n_disp), np.float32)
        v_r = np.empty((h, w, n_disp), np.float32)
        _shifted_stats(mu_r.astype(np.float32), var_r.astype(np.float32), min_disparity, n_disp, m_r, v_r)
        cov = e_lr - mu_l.astype(np.float32)[:, :, None] * m_r
        den = np.sqrt(var_l.astype(np.float32)[:, :, None] * v_r)
        rho = np.where(den > eps, cov / np.maximum(den, eps), 0.0)
        total += (1.0 - np.clip(rho, -1.0, 1.0)).astype(np.float32)
    invalid = 2.0 * n_ch
    total[:, ~valid_match_mask(w, min_disparity, n_disp)] = invalid
    return CostVolume(total, min_disparity, invalid)
