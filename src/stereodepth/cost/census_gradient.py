"""Census plus a truncated gradient term: the census Hamming distance, with a weighted, truncated absolute
difference of the intensity gradients added where census alone is ambiguous::

    C(p, d) = census(p, d) + lambda * min(|dI_L - dI_R|, T)

with ``|dI_L - dI_R|`` the gradient cost of :mod:`stereodepth.cost.gradient` (x and y central differences, summed).
Census captures the local ordering of intensities; the gradient term adds how strong the edges are, which helps
on weak textures (Hirschmüller & Scharstein, TPAMI 2009, compare both families). Costs are rounded to integers so
that SGM aggregates them exactly.

The sum is exact for any weight and truncation: the volume is uint16 while its bound
``census_max + round(lambda * min(T, G_max))`` fits (G_max, the largest gradient cost of the pair, bounds the term
when ``T = inf``), and uint32 beyond (SGM then quantises it to its 16-bit range, as it does any wide volume).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..errors import InvalidInputError
from ..images import validate_disparity_range, validate_pair
from .census import census
from .gradient import gradient
from .volume import CostVolume


def census_gradient(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0,
                    *, window: tuple[int, int] = (9, 7), gradient_weight: float = 1.0, truncation: float = 15.0,
                    memory_budget: int | None = None) -> CostVolume:
    """Integer volume ``census + round(gradient_weight * min(gradient cost, truncation))``
    (uint16, uint32 when the bound does not fit 16 bits).

    Parameters:
        left, right: the rectified pair, same shape, gray or colour, on the 8-bit scale (see
            :mod:`stereodepth.images`); left is the reference.
        max_disparity, min_disparity: the inclusive integer disparity range searched, px; ``min_disparity`` default 0.
        window: census window (width, height), odd sides, at most 64 bits. Default (9, 7).
        gradient_weight: lambda, census bits per 8-bit level of gradient difference, >= 0. Default 1.
        truncation: T, the cap on the gradient cost, in 8-bit levels per pixel, > 0 (``inf``: none). Default 15.
        memory_budget: bytes the census and gradient volumes may take each (default 4 GiB); checked before
            allocating.

    Returns:
        :class:`~stereodepth.cost.CostVolume` (H, W, D), uint16 or uint32, in census bits.

    Raises:
        InvalidInputError: a bad pair, range or window, ``gradient_weight`` < 0 or ``truncation`` <= 0.
        MemoryBudgetError: a volume would exceed ``memory_budget``.

    References:
        R. Zabih and J. Woodfill, "Non-parametric local transforms for computing visual correspondence", ECCV 1994,
        doi:10.1007/BFb0028345.
        H. Hirschmüller and D. Scharstein, "Evaluation of stereo matching costs on images with radiometric
        differences", IEEE TPAMI 31(9), 2009.
    """
    validate_pair(left, right)
    validate_disparity_range(max_disparity, min_disparity, left.shape[1])
    if not gradient_weight >= 0 or not truncation > 0:
        raise InvalidInputError(f"need gradient_weight >= 0 and truncation > 0, got {gradient_weight}, {truncation}")
    c = census(left, right, max_disparity, min_disparity, window=window, memory_budget=memory_budget)
    g = gradient(left, right, max_disparity, min_disparity, truncation=truncation, memory_budget=memory_budget)
    # g.invalid_cost = min(T, G_max) bounds every gradient cost, also for T = inf
    bound = float(c.invalid_cost) + float(np.rint(np.float32(gradient_weight) * np.float32(g.invalid_cost)))
    dtype = np.uint16 if bound <= np.iinfo(np.uint16).max else np.uint32
    total = np.empty(c.data.shape, dtype)
    _add_rounded(c.data, np.ascontiguousarray(g.data, np.float32), np.float32(gradient_weight), total)
    return CostVolume(total, c.d_min, bound)


@njit(cache=True, parallel=True)
def _add_rounded(census_cost, gradient_cost, weight, out):
    # out = census + rint(weight * gradient) in one pass over the volume (NumPy's way took four, with temporaries);
    # float32 product, round half to even, as np.rint: the same integers
    h, w, n = census_cost.shape
    for y in prange(h):
        for x in range(w):
            for d in range(n):
                out[y, x, d] = census_cost[y, x, d] + np.int64(np.rint(weight * gradient_cost[y, x, d]))
