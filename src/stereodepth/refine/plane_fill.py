"""Plane-based hole filling and the weighted median of PatchMatch Stereo (Bleyer, Rhemann & Rother, BMVC 2011).

:func:`fill_from_planes`: an invalid pixel p takes the planes f_L and f_R of the nearest valid pixels to its left
and right on the same row, evaluated at p, and keeps the lower disparity min(f_L(p), f_R(p)) (occlusions belong to
the background). A row with valid pixels on one side only takes that side's plane.

:func:`weighted_median`: each pixel of ``mask`` gets the weighted median of the disparities in the window around it,
with the adaptive support weights w(p, q) = exp(-||I_p - I_q||_1 / gamma); other pixels keep their value.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..errors import InvalidInputError


@njit(cache=True, parallel=True)
def _fill_rows(disp, planes, out):
    h, w = disp.shape
    for y in prange(h):
        left = -1
        nxt = np.empty(w, np.int64)  # nearest valid column at or right of x
        k = -1
        for x in range(w - 1, -1, -1):
            if not np.isnan(disp[y, x]):
                k = x
            nxt[x] = k
        for x in range(w):
            if not np.isnan(disp[y, x]):
                out[y, x] = disp[y, x]
                left = x
                continue
            best = np.inf
            for q in (left, nxt[x]):
                if q >= 0:
                    d = planes[y, q, 0] * x + planes[y, q, 1] * y + planes[y, q, 2]
                    best = min(best, d)
            out[y, x] = best if best < np.inf else np.nan


@njit(cache=True, inline="always")
def _swap(vals, wts, i, j):
    vals[i], vals[j] = vals[j], vals[i]
    wts[i], wts[j] = wts[j], wts[i]


@njit(cache=True)
def _select(vals, wts, n, half, guess):
    # The smallest value v with sum(w_q : d_q <= v) >= half, by a weighted quickselect: a three-way partition
    # around a pivot p (median of three) gives the weight below p and at p; the answer is p, or lies in the
    # part below (that weight alone reaches half) or above (after adding both). Expected O(n), no sort.
    lo, hi, below = 0, n, 0.0
    while hi - lo > 8:
        a, b, c = vals[lo], vals[(lo + hi) // 2], vals[hi - 1]
        p = max(min(a, b), min(max(a, b), c))
        if lo == 0 and hi == n and min(a, b, c) <= guess <= max(a, b, c):
            p = guess  # the first split at the answer of the previous pixel, often the answer here too
        lt, i, gt = lo, lo, hi
        w_lt = 0.0
        w_eq = 0.0
        while i < gt:
            v = vals[i]
            if v < p:
                w_lt += wts[i]
                _swap(vals, wts, i, lt)
                lt += 1
                i += 1
            elif v > p:
                gt -= 1
                _swap(vals, wts, i, gt)
            else:
                w_eq += wts[i]
                i += 1
        if below + w_lt >= half:
            hi = lt
        elif below + w_lt + w_eq >= half:
            return p
        else:
            below += w_lt + w_eq
            lo = gt
    for i in range(lo + 1, hi):  # a few left: insertion sort, then the running sum
        v, wt = vals[i], wts[i]
        j = i - 1
        while j >= lo and vals[j] > v:
            vals[j + 1], wts[j + 1] = vals[j], wts[j]
            j -= 1
        vals[j + 1], wts[j + 1] = v, wt
    for i in range(lo, hi):
        below += wts[i]
        if below >= half:
            return vals[i]
    return vals[hi - 1]  # rounding of the sums left the total a hair under half


@njit(cache=True, parallel=True)
def _weighted_median(disp, image, ys, xs, radius, wlut, out):
    # its own pixel and window scans, like bilateral._filter (why: consistency.py, above right_match); the masked
    # pixels cluster (occlusions), so the threads share out a flat list of them, not the rows
    h, w = disp.shape
    nch = image.shape[2]
    side = 2 * radius + 1
    m = ys.shape[0]
    block = 256
    for b in prange((m + block - 1) // block):
        vals = np.empty(side * side, np.float32)
        wts = np.empty(side * side, np.float64)
        guess = np.float32(np.nan)
        for k in range(b * block, min(m, (b + 1) * block)):
            y, x = ys[k], xs[k]
            n = 0
            total = 0.0
            for yy in range(max(0, y - radius), min(h, y + radius + 1)):
                for xx in range(max(0, x - radius), min(w, x + radius + 1)):
                    d = disp[yy, xx]
                    if np.isnan(d):
                        continue
                    dist = 0.0
                    for ch in range(nch):
                        dist += abs(image[y, x, ch] - image[yy, xx, ch])
                    vals[n] = d
                    wts[n] = wlut[min(int(dist), wlut.shape[0] - 1)]
                    total += wts[n]
                    n += 1
            if n > 0:
                guess = _select(vals, wts, n, 0.5 * total, guess)
                out[y, x] = guess


def fill_from_planes(disp: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Fill NaN disparities from the planes of the nearest valid pixels on their row (the lower of the two).

    Args:
        disp: float32 (H, W) disparities, NaN = invalid (not modified).
        planes: (H, W, 3) planes d = a x + b y + c of every pixel (pixel coordinates of ``disp``).
    Returns a float32 copy; rows without any valid pixel stay NaN.
    """
    if not isinstance(disp, np.ndarray) or disp.ndim != 2:
        raise InvalidInputError(f"disparity must be a 2-D array, got {getattr(disp, 'shape', type(disp).__name__)}")
    if not isinstance(planes, np.ndarray) or planes.shape != disp.shape + (3,):
        raise InvalidInputError(f"planes must be (H, W, 3) = {disp.shape + (3,)}, got "
                                f"{getattr(planes, 'shape', type(planes).__name__)}")
    out = np.empty(disp.shape, np.float32)
    _fill_rows(np.ascontiguousarray(disp, np.float32), np.ascontiguousarray(planes, np.float64), out)
    return out


def weighted_median(disp: np.ndarray, image: np.ndarray, mask: np.ndarray, radius: int = 10,
                    gamma: float = 10.0) -> np.ndarray:
    """Weighted median of ``disp`` at the pixels of ``mask`` (weights exp(-||I_p - I_q||_1 / gamma)).

    Args:
        disp: float32 (H, W) disparities; NaN neighbours are ignored.
        image: (H, W) or (H, W, C) guide on the 8-bit scale.
        mask: boolean (H, W), the pixels to filter.
        radius: half-size of the window (px), default 10; gamma: colour scale (8-bit L1 units), default 10.
    """
    if not isinstance(radius, (int, np.integer)) or radius < 1:
        raise InvalidInputError(f"weighted median radius must be an integer >= 1, got {radius!r}")
    if not gamma > 0:
        raise InvalidInputError(f"weighted median gamma must be > 0, got {gamma!r}")
    img = np.asarray(image, np.float32)
    img = img[:, :, None] if img.ndim == 2 else img
    if img.shape[:2] != disp.shape or mask.shape != disp.shape:
        raise InvalidInputError(f"image {img.shape[:2]}, mask {mask.shape} and disparity {disp.shape} differ in size")
    wlut = np.exp(-np.arange(255 * img.shape[2] + 1, dtype=np.float64) / float(gamma))
    values = np.ascontiguousarray(disp, np.float32)
    out = values.copy()
    ys, xs = np.nonzero(np.asarray(mask, np.bool_))
    _weighted_median(values, np.ascontiguousarray(img), ys.astype(np.int64), xs.astype(np.int64), int(radius), wlut,
                     out)
    return out
