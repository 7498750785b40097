"""Left-right consistency check and uniqueness ratio: invalidate pixels whose match is not trustworthy.

Left-right check (e.g. Fua 1993; Hirschmüller 2008, sec. 3.3): a left pixel x with disparity d_L keeps it only
if the right view's winner at x - round(d_L) agrees, |d_L - d_R(x - round(d_L))| <= max_diff. Occluded pixels and
mismatches fail it. The right-view disparity comes from the same (aggregated) cost volume: d_R(x') =
argmin_d C(x' + d, d) (see optimize.wta.winners).

Uniqueness ratio (as in OpenCV's StereoSGBM): the winner must beat every cost more than one disparity away from it
by a margin, second > best * (1 + ratio); ties and flat cost curves fail.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..errors import InvalidInputError


# The refine/ kernels (here, interpolate, subpixel, bilateral, plane_fill, ...) each write out their own scan over
# the pixels, with NaN passed through unchanged: a shared scan would take the per-pixel step as a function argument,
# and Numba caches no kernel that takes one (it recompiles in every new process; checked with Numba 0.68.1). What a
# step shares is an inline helper instead, such as right_match below.
@njit(cache=True, inline="always")
def right_match(disparity_right, y, x, d):
    """The right-view column x - round(d) that left pixel (x, y) with disparity d matches, and the right view's
    disparity there (NaN when the column leaves the image). Shared by the check and the occlusion test."""
    xr = x - int(np.floor(d + 0.5))
    if xr < 0 or xr >= disparity_right.shape[1]:
        return xr, np.float32(np.nan)
    return xr, disparity_right[y, xr]


@njit(parallel=True, cache=True)
def _lr_check(disparity_left, disparity_right, max_diff, out):
    # its own pixel scan, like interpolate._occlusions and subpixel._refine (why: above right_match)
    h, w = disparity_left.shape
    for y in prange(h):
        for x in range(w):
            d = disparity_left[y, x]
            out[y, x] = d
            if np.isnan(d):
                continue
            _, dr = right_match(disparity_right, y, x, d)
            if np.isnan(dr) or abs(d - dr) > max_diff:
                out[y, x] = np.nan


def left_right_check(disparity_left: np.ndarray, disparity_right: np.ndarray, max_diff: float = 1.0) -> np.ndarray:
    """Copy of ``disparity_left`` with NaN where the right-view disparity disagrees by more than ``max_diff`` px.

    ``disparity_right`` is indexed by right-image column: pixel x' of the right view matches x' + d_R of the left.

    Parameters:
        disparity_left: (H, W) disparities of the left view, NaN = invalid.
        disparity_right: (H, W) disparities of the right view (d_R(x') for the right pixel x').
        max_diff: the largest |d_L(x) - d_R(x - d_L(x))| kept, px. Default 1.

    Returns:
        float32 (H, W) copy of ``disparity_left`` with NaN where the views disagree.

    Raises:
        InvalidInputError: the maps differ in shape, or ``max_diff`` < 0.
    """
    if disparity_left.shape != disparity_right.shape:
        raise InvalidInputError(
            f"left and right disparity maps differ in shape: {disparity_left.shape} vs {disparity_right.shape}")
    if not max_diff >= 0:
        raise InvalidInputError(f"max_diff must be >= 0, got {max_diff}")
    out = np.empty(disparity_left.shape, np.float32)
    _lr_check(np.ascontiguousarray(disparity_left, np.float32), np.ascontiguousarray(disparity_right, np.float32),
              float(max_diff), out)
    return out


def uniqueness_mask(best: np.ndarray, second: np.ndarray, ratio: float) -> np.ndarray:
    """True where the winner is unique: second > best * (1 + ratio), or there is no second candidate."""
    if not ratio >= 0:
        raise InvalidInputError(f"uniqueness ratio must be >= 0, got {ratio}")
    return second > best * np.float32(1.0 + ratio)
