"""NaN-aware median filter of a disparity map.

Each valid pixel takes the median of the valid disparities in the (size x size) window around it (for an even
count, the mean of the two middle values); invalid (NaN) pixels stay invalid, so the filter removes isolated
outliers and smooths noise without inventing values in holes.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..errors import InvalidInputError


@njit(cache=True, inline="always")
def insert_sorted(buf, n, value):
    """Insert ``value`` into the ascending ``buf[:n]`` (insertion sort step); returns the new count n + 1."""
    j = n
    while j > 0 and buf[j - 1] > value:
        buf[j] = buf[j - 1]
        j -= 1
    buf[j] = value
    return n + 1


@njit(cache=True, inline="always")
def _sort2(a, b):
    return min(a, b), max(a, b)


@njit(cache=True, inline="always")
def _median9(a0, a1, a2, a3, a4, a5, a6, a7, a8):
    # Paeth's 19-exchange median-of-9 network on scalars: branch-free, so the loop over x vectorises
    a1, a2 = _sort2(a1, a2)
    a4, a5 = _sort2(a4, a5)
    a7, a8 = _sort2(a7, a8)
    a0, a1 = _sort2(a0, a1)
    a3, a4 = _sort2(a3, a4)
    a6, a7 = _sort2(a6, a7)
    a1, a2 = _sort2(a1, a2)
    a4, a5 = _sort2(a4, a5)
    a7, a8 = _sort2(a7, a8)
    a0, a3 = _sort2(a0, a3)
    a5, a8 = _sort2(a5, a8)
    a4, a7 = _sort2(a4, a7)
    a3, a6 = _sort2(a3, a6)
    a1, a4 = _sort2(a1, a4)
    a2, a5 = _sort2(a2, a5)
    a4, a7 = _sort2(a4, a7)
    a4, a2 = _sort2(a4, a2)
    a6, a4 = _sort2(a6, a4)
    a4, a2 = _sort2(a4, a2)
    return a4


@njit(cache=True)
def _median3_slow(disp, y, x, buf):
    # the median of the valid values of the (clipped) 3 x 3 window: for borders and windows with a NaN
    h, w = disp.shape
    n = 0
    for yy in range(max(0, y - 1), min(h, y + 2)):
        for xx in range(max(0, x - 1), min(w, x + 2)):
            v = disp[yy, xx]
            if not np.isnan(v):
                n = insert_sorted(buf, n, v)
    return buf[n // 2] if n % 2 == 1 else np.float32(0.5) * (buf[n // 2 - 1] + buf[n // 2])


@njit(parallel=True, cache=True)
def _median3(disp, out):
    # Interior rows in two passes: the network for every x (vectorised), with a flag where the window holds a NaN
    # (a NaN anywhere makes the window's sum NaN); then those pixels, and the border, take the slow path.
    h, w = disp.shape
    for y in prange(h):
        buf = np.empty(9, np.float32)
        o = out[y]
        if 0 < y < h - 1 and w > 2:
            r0, r1, r2 = disp[y - 1], disp[y], disp[y + 1]
            bad = np.empty(w, np.bool_)
            for x in range(1, w - 1):
                a0, a1, a2 = r0[x - 1], r0[x], r0[x + 1]
                a3, a4, a5 = r1[x - 1], r1[x], r1[x + 1]
                a6, a7, a8 = r2[x - 1], r2[x], r2[x + 1]
                total = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + a8
                bad[x] = total != total
                o[x] = _median9(a0, a1, a2, a3, a4, a5, a6, a7, a8)
            bad[0] = True
            bad[w - 1] = True
            for x in range(w):
                if bad[x]:
                    o[x] = np.nan if np.isnan(r1[x]) else _median3_slow(disp, y, x, buf)
        else:
            for x in range(w):
                o[x] = np.nan if np.isnan(disp[y, x]) else _median3_slow(disp, y, x, buf)


@njit(parallel=True, cache=True)
def _median(disp, radius, out):
    h, w = disp.shape
    n_max = (2 * radius + 1) ** 2
    for y in prange(h):
        buf = np.empty(n_max, np.float32)
        for x in range(w):
            if np.isnan(disp[y, x]):
                out[y, x] = np.nan
                continue
            n = 0
            for yy in range(max(0, y - radius), min(h, y + radius + 1)):
                for xx in range(max(0, x - radius), min(w, x + radius + 1)):
                    v = disp[yy, xx]
                    if not np.isnan(v):
                        n = insert_sorted(buf, n, v)
            if n % 2 == 1:
                out[y, x] = buf[n // 2]
            else:
                out[y, x] = np.float32(0.5) * (buf[n // 2 - 1] + buf[n // 2])


def median_filter(disparity: np.ndarray, size: int = 3) -> np.ndarray:
    """NaN-aware median over a (size x size) window, size odd >= 1. Returns a new float32 array."""
    if not isinstance(size, (int, np.integer)) or size < 1 or size % 2 == 0:
        raise InvalidInputError(f"median window size must be an odd integer >= 1, got {size!r}")
    out = np.empty(disparity.shape, np.float32)
    src = np.ascontiguousarray(disparity, np.float32)
    if size == 3:
        _median3(src, out)
    else:
        _median(src, int(size) // 2, out)
    return out
