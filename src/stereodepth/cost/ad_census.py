"""AD-Census: absolute colour differences and census, each robustly normalised, then summed (Mei et al., "On
building an accurate stereo matching system on graphics hardware", ICCV Workshops 2011).

    C_AD(p, d)  = (1 / C) sum_c |I_L,c(p) - I_R,c(p - d)|          (mean over the colour channels)
    C(p, d)     = rho(C_census(p, d), lambda_census) + rho(C_AD(p, d), lambda_ad),   rho(c, lambda) = 1 - exp(-c / lambda)

C_census is the Hamming distance of census codes of the gray image (``window`` = (width, height), default
9 x 7 as in the paper). rho maps each term into [0, 1), so neither dominates and outliers saturate. The
paper's lambda_ad = 10 and lambda_census = 30 are the defaults. Costs lie in [0, 2); disparities whose right pixel
leaves the image hold ``invalid_cost = 2``. Use SGM penalties on this scale (Mei et al. use P1 = 1, P2 = 3).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..errors import InvalidInputError
from ..images import as_channels, to_gray, validate_disparity_range, validate_pair
from .census import census
from .out_of_view import fill_out_of_view, in_view
from .volume import CostVolume, check_budget

INVALID_COST = 2.0


@njit(cache=True, parallel=True)
def _combine(hamming, cl, cr, d_min, lambda_census, lambda_ad):
    # the cells in view; fill_out_of_view writes the others (why the loop is
    # not shared: cost/out_of_view.py)
    h, w, n_disp = hamming.shape
    nch = cl.shape[2]
    out = np.empty((h, w, n_disp), np.float32)
    for y in prange(h):
        for x in range(w):
            lo, hi = in_view(x, w, d_min, n_disp)
            for i in range(lo, hi):
                xr = x - (d_min + i)
                ad = np.float32(0.0)
                for c in range(nch):
                    ad += abs(cl[y, x, c] - cr[y, xr, c])
                ad /= nch
                out[y, x, i] = (np.float32(2.0) - np.exp(-np.float32(hamming[y, x, i]) / lambda_census)
                                - np.exp(-ad / lambda_ad))
    return out


def ad_census(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0, *,
              lambda_ad: float = 10.0, lambda_census: float = 30.0, window: tuple[int, int] = (9, 7),
              memory_budget: int | None = None) -> CostVolume:
    """The AD-Census cost of Mei et al. 2011, float32 in [0, 2):
    ``C = 2 - exp(-C_census / lambda_census) - exp(-C_AD / lambda_ad)`` (see the module docstring).

    Parameters:
        left, right: the rectified pair (same shape; gray or colour, on the 8-bit scale).
        max_disparity, min_disparity: the inclusive integer disparity range (px); min default 0.
        lambda_ad: scale of the colour term, in 8-bit intensity levels. Default 10.
        lambda_census: scale of the census term, in bits. Default 30.
        window: census window (width, height), odd sides, at most 64 bits. Default (9, 7).
        memory_budget: bytes the volume and its working copy may take (default 4 GiB); checked before allocating.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` (H, W, D) with ``invalid_cost = 2`` where the right pixel
        leaves the image.

    Raises:
        InvalidInputError: a bad pair, range, window, or a lambda <= 0.
        MemoryBudgetError: the volume would exceed ``memory_budget``.

    References:
        X. Mei, X. Sun, M. Zhou, S. Jiao, H. Wang and X. Zhang, "On building an accurate stereo matching system
        on graphics hardware", ICCV Workshops 2011.

    Example:
        >>> import numpy as np
        >>> rng = np.random.default_rng(0)
        >>> right = rng.integers(0, 256, (20, 40, 3)).astype(np.uint8)
        >>> left = np.roll(right, 4, axis=1)
        >>> vol = ad_census(left, right, 8)
        >>> int(vol.data[10, 30].argmin()), float(vol.data[10, 30, 4])
        (4, 0.0)
    """
    validate_pair(left, right)
    max_disparity, min_disparity = validate_disparity_range(max_disparity, min_disparity, left.shape[1])
    for name, value in (("lambda_ad", lambda_ad), ("lambda_census", lambda_census)):
        if not float(value) > 0:
            raise InvalidInputError(f"{name} must be > 0, got {value!r}")
    h, w = left.shape[:2]
    n_disp = max_disparity - min_disparity + 1
    check_budget(h, w, n_disp, 4, 1.3, memory_budget, "AD-Census cost volume")
    hamming = census(to_gray(left), to_gray(right), max_disparity, min_disparity,
                     window=window)
    data = _combine(np.ascontiguousarray(hamming.data), as_channels(left), as_channels(right), min_disparity,
                    np.float32(lambda_census), np.float32(lambda_ad))
    fill_out_of_view(data, min_disparity, np.float32(INVALID_COST))
    return CostVolume(data, min_disparity, INVALID_COST)
