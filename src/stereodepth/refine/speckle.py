"""Speckle removal: invalidate small connected regions of similar disparity.

Pixels are 4-connected when both are valid and their disparities differ by at most ``max_diff``. Every connected
component with fewer than ``max_size`` pixels is set to NaN (the same rule as OpenCV's filterSpeckles, but with NaN
as the invalid value). Mismatches tend to form such small islands; real surfaces form large regions.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import InvalidInputError


@njit(cache=True, nogil=True)  # the video loop decodes and writes frames in other threads meanwhile
def _speckles(disp, max_size, max_diff, out):
    h, w = disp.shape
    label = np.zeros((h, w), np.int32)
    stack = np.empty(h * w, np.int64)
    region = np.empty(h * w, np.int64)
    current = 0
    for y0 in range(h):
        for x0 in range(w):
            if label[y0, x0] != 0 or np.isnan(disp[y0, x0]):
                continue
            current += 1
            label[y0, x0] = current
            top = 0
            n = 0
            stack[top] = y0 * w + x0
            top += 1
            while top > 0:
                top -= 1
                p = stack[top]
                region[n] = p
                n += 1
                y = p // w
                x = p - y * w
                d = disp[y, x]
                for k in range(4):
                    yy = y + (1 if k == 0 else -1 if k == 1 else 0)
                    xx = x + (1 if k == 2 else -1 if k == 3 else 0)
                    if 0 <= yy < h and 0 <= xx < w and label[yy, xx] == 0:
                        v = disp[yy, xx]
                        if not np.isnan(v) and abs(v - d) <= max_diff:
                            label[yy, xx] = current
                            stack[top] = yy * w + xx
                            top += 1
            if n < max_size:
                for i in range(n):
                    p = region[i]
                    out[p // w, p % w] = np.nan


def remove_speckles(disparity: np.ndarray, *, max_size: int = 100, max_diff: float = 1.0) -> np.ndarray:
    """Copy of ``disparity`` with components of fewer than ``max_size`` pixels (4-connected, steps <= max_diff)
    set to NaN.

    Parameters:
        disparity: (H, W) float disparity map, NaN = invalid; not modified.
        max_size: components with fewer pixels than this are removed, px (an area). Default 100.
        max_diff: largest disparity step inside a component between 4-neighbours, px. Default 1.

    Returns:
        float32 (H, W) copy with the small components set to NaN.

    Raises:
        InvalidInputError: a map of the wrong shape or dtype, or a bad parameter.
    """
    if max_size < 0:
        raise InvalidInputError(f"speckle max_size must be >= 0, got {max_size}")
    if not max_diff >= 0:
        raise InvalidInputError(f"speckle max_diff must be >= 0, got {max_diff}")
    src = np.ascontiguousarray(disparity, np.float32)
    out = src.copy()
    _speckles(src, int(max_size), float(max_diff), out)
    return out
