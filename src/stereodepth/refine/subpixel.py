"""Sub-pixel disparity from the costs around the integer winner.

With c-, c0, c+ the costs at d - 1, d, d + 1:

- parabola: d + (c- - c+) / (2 (c- - 2 c0 + c+)), the vertex of the parabola through the three points;
- equiangular (Shimizu & Okutomi 2001 "symmetric V"): d + (c- - c+) / (2 (max(c-, c+) - c0)), the meeting point
  of two lines of opposite slope; less biased towards integers for window costs such as SAD and census.

The offset is clamped to [-0.5, 0.5]; winners at either end of the range and flat minima are left unchanged.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
from numba import njit, prange

from ..cost.volume import CostVolume
from ..errors import InvalidInputError

#: The sub-pixel fits.
SubpixelMethod = Literal["parabola", "equiangular"]
METHODS: tuple[str, ...] = get_args(SubpixelMethod)


@njit(cache=True, inline="always")
def _offset(c, k, equiangular):
    # the fitted minimum's offset from slice k of the cost curve c, 0 at the ends and on flat minima
    if k <= 0 or k >= c.shape[0] - 1:
        return 0.0
    cm, c0, cp = float(c[k - 1]), float(c[k]), float(c[k + 1])
    den = 2.0 * (max(cm, cp) - c0) if equiangular else 2.0 * (cm - 2.0 * c0 + cp)
    return min(0.5, max(-0.5, (cm - cp) / den)) if den > 0.0 else 0.0


@njit(parallel=True, cache=True)
def _subpixel(data, index, equiangular, out):
    h, w, n_disp = data.shape
    for y in prange(h):
        for x in range(w):
            out[y, x] = out[y, x] + _offset(data[y, x], index[y, x], equiangular)


def subpixel_offsets(volume: CostVolume, index: np.ndarray, *, method: SubpixelMethod = "parabola") -> np.ndarray:
    """float32 (H, W) sub-pixel offsets in [-0.5, 0.5] around the integer winners ``index`` (slice indices).

    Parameters:
        volume: the cost volume (lower = better).
        index: (H, W) integer slice indices of the winners.
        method: "parabola" or "equiangular" (see :func:`refine_subpixel`). Default "parabola".

    Returns:
        float32 (H, W) offsets in [-0.5, 0.5].

    Raises:
        InvalidInputError: an unknown method.
    """
    if method not in METHODS:
        raise InvalidInputError(f"unknown sub-pixel method {method!r}; choose one of {', '.join(METHODS)}")
    out = np.zeros(index.shape, np.float32)
    _subpixel(np.ascontiguousarray(volume.data), np.ascontiguousarray(index, dtype=np.int32),
              method == "equiangular", out)
    return out


@njit(parallel=True, cache=True)
def _refine(data, disparity, d_min, equiangular, out):
    # its own pixel scan, like consistency._lr_check (why: consistency.py, above right_match)
    h, w, n_disp = data.shape
    for y in prange(h):
        for x in range(w):
            d = disparity[y, x]
            out[y, x] = d
            if np.isnan(d):
                continue
            k = min(max(int(d) - d_min, 0), n_disp - 1)
            out[y, x] = d + _offset(data[y, x], k, equiangular)


def refine_subpixel(volume: CostVolume, disparity: np.ndarray, *, method: SubpixelMethod = "parabola") -> np.ndarray:
    """Sub-pixel disparities from integer ``disparity`` values (NaN stays NaN).

    Parameters:
        volume: the cost volume whose winners ``disparity`` holds (lower = better).
        disparity: (H, W) integer-valued winners, NaN = invalid.
        method: "parabola" (a parabola through the winner and its neighbours) or "equiangular" (two lines of
            equal and opposite slope). Default "parabola".

    Returns:
        float32 (H, W): winner + offset in [-0.5, 0.5] where both neighbours exist; NaN stays NaN.

    Raises:
        InvalidInputError: an unknown method.
    """
    if method not in METHODS:
        raise InvalidInputError(f"unknown sub-pixel method {method!r}; choose one of {', '.join(METHODS)}")
    out = np.empty(disparity.shape, np.float32)
    _refine(volume.data, np.ascontiguousarray(disparity, np.float32), volume.d_min, method == "equiangular", out)
    return out
