"""A neutral data term for the disparities whose match leaves the right image.

Left pixel x has no match at d > x (nor, for negative disparities, at d < x - W + 1). By default a volume holds
its ``invalid_cost`` there, the largest cost it can hold, so every optimizer is pushed to an in-image disparity:
in the left band x < d_max the winner becomes a wrong match wherever the true disparity is larger than x (OpenCV
leaves that band unmatched). Giving those cells a neutral cost instead,

    C(p, d) = f * mean_{d' in view} C(p, d')     for the disparities d out of view at p, 0 <= f <= 1,

makes being unmatched a possible answer with a price, not an infinite one (as the occlusion cost of scanline DP
does): where no in-image match is clearly better than the pixel's average, the winner is a disparity out of
view, which the left-right check rejects (its match leaves the image) and the hole filling replaces from the
neighbours, instead of a confident wrong match that passes every check. On the 15 MiddEval3 quarter-size
training scenes f = 0.75 lowered the bad-2 of the band pixels (x < true d) from 55.6 % to 43.9 % and the default
preset's mean bad-2 from 16.38 % to 15.86 % (benchmarks/RESULTS.md, section 1).

A pixel with no disparity in view keeps its costs (all ``invalid_cost``: already flat). ``invalid_cost`` stays an
upper bound of the volume, since the mean of real costs is at most their maximum.

The module also holds the one definition of which cells are in view (:func:`in_view`) and the kernel that writes
``invalid_cost`` into the others (:func:`fill_out_of_view`): the cost kernels compute only the cells in view and
leave the rest to it.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..errors import InvalidInputError
from .volume import CostVolume


# Every cost kernel walks the cells in view with this loop (pixelwise._pixelwise, feature_difference._feature_ad,
# mutual_information._table_volume, ad_census._combine, ...). The loop stays written out in each: one shared loop
# would take the cell cost as a function argument or a closure, and Numba caches neither (it would recompile in
# every process; checked with Numba 0.68), while one kernel with a ``kind`` switch would join kernels whose inputs
# differ (float features, quantised intensities with tables, census distances).
@njit(cache=True, inline="always")
def in_view(x, width, d_min, n_disp):
    """Slices ``i_lo .. i_hi - 1`` of left column ``x`` whose match ``x - d_min - i`` lies in [0, width), i.e.
    ``x - width + 1 <= d <= x``; empty (``i_lo >= i_hi``) when none does."""
    return max(0, x - d_min - width + 1), min(n_disp, x - d_min + 1)


@njit(parallel=True, cache=True)
def fill_out_of_view(out, d_min, invalid):
    """Write ``invalid`` into every cell of the (H, W, D) array ``out`` whose match leaves the right image."""
    h, w, n_disp = out.shape
    for y in prange(h):
        for x in range(w):
            lo, hi = in_view(x, w, d_min, n_disp)
            for i in range(min(lo, n_disp)):
                out[y, x, i] = invalid
            for i in range(max(hi, 0), n_disp):
                out[y, x, i] = invalid


@njit(parallel=True, cache=True)
def _neutral_out_of_view(data, d_min, factor, integral):
    h, w, n_disp = data.shape
    for y in prange(h):
        for x in range(w):
            k_lo, k_end = in_view(x, w, d_min, n_disp)
            k_hi = k_end - 1
            if k_lo > k_hi or (k_lo == 0 and k_hi == n_disp - 1):
                continue
            total = 0.0
            for k in range(k_lo, k_hi + 1):
                total += float(data[y, x, k])
            value = factor * total / (k_hi - k_lo + 1)
            if integral:
                value = np.rint(value)
            for k in range(k_lo):
                data[y, x, k] = value
            for k in range(k_hi + 1, n_disp):
                data[y, x, k] = value


def neutral_out_of_view(volume: CostVolume, factor: float = 0.75, inplace: bool = False) -> CostVolume:
    """``volume`` with every out-of-image cell set to ``factor`` times the mean of its pixel's in-image costs.

    Integer volumes are rounded to the nearest integer. ``inplace=True`` overwrites ``volume.data`` (for a volume
    the caller owns) instead of copying it.

    Parameters:
        volume: the (H, W, D) cost volume.
        factor: the multiple of the pixel's mean in-image cost given to its out-of-image cells. Default 0.75.
        inplace: overwrite ``volume.data`` instead of copying it. Default False.

    Returns:
        :class:`~stereodepth.cost.CostVolume` of the same dtype and shape.

    Example:
        >>> import numpy as np
        >>> v = CostVolume(np.array([[[2, 4, 9], [2, 4, 9]]], np.uint8), 0, 9.0)
        >>> neutral_out_of_view(v, 0.5).data[0].tolist()   # x = 0 sees d = 0 only, x = 1 sees d <= 1
        [[2, 1, 1], [2, 4, 2]]
    """
    if isinstance(factor, bool) or not isinstance(factor, (int, float, np.floating, np.integer)) \
            or not 0 <= factor <= 1:
        raise InvalidInputError(f"out_of_view must be a factor in [0, 1], got {factor!r}")
    data = volume.data if inplace else volume.data.copy()
    _neutral_out_of_view(data, int(volume.d_min), float(factor), bool(np.issubdtype(data.dtype, np.integer)))
    return volume if inplace else volume.with_data(data)
