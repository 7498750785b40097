"""Hole filling that tells occlusions from mismatches (after Hirschmüller, TPAMI 2008, sec. 3.4).

An *occluded* pixel (one the right camera cannot see) lies on the background, which in a rectified pair extends
along the row: it takes the KITTI devkit's row fill, the smaller of the valid disparities left and right of its
hole. A *mismatched* pixel (an ambiguous or rejected match on a visible surface) looks along 8 directions for the
nearest valid disparity and takes the second-lowest of those values: low = far, which keeps foreground from
bleeding into the hole, and the second one rather than the lowest to resist a single outlier. (On the MiddEval3
quarter-size training set this beat both the row fill alone and the median of the 8 directions.)

Occlusions are classified by the left-right check: left pixel x with disparity d_L fails it *because of* an
occlusion when the right view's winner at x - d_L is nearer, d_R(x - d_L) > d_L + tolerance, i.e. something in front
hides the point from the right camera (see :func:`occlusion_mask`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .consistency import right_match
from .fill import fill_background
from .median import insert_sorted

_DIRS = np.array([(0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)], np.int64)


@njit(cache=True)
def _nearest_along(disparity, dy, dx, out):
    # out[y, x] = the last valid disparity met walking from the border towards (y, x) in direction (dy, dx)
    h, w = disparity.shape
    ys = range(h) if dy >= 0 else range(h - 1, -1, -1)
    xs_fwd = dx >= 0
    for y in ys:
        for i in range(w):
            x = i if xs_fwd else w - 1 - i
            py, px = y - dy, x - dx
            prev = np.nan
            if 0 <= py < h and 0 <= px < w:
                v = disparity[py, px]
                prev = v if not np.isnan(v) else out[py, px]
            out[y, x] = prev


@njit(parallel=True, cache=True)
def _nearest_all(disparity, dirs, out):
    for k in prange(dirs.shape[0]):
        _nearest_along(disparity, dirs[k, 0], dirs[k, 1], out[k])


@njit(parallel=True, cache=True)
def _choose(disparity, occluded, cand, row_fill, out):
    n_dirs, h, w = cand.shape
    for y in prange(h):
        buf = np.empty(n_dirs, np.float32)
        for x in range(w):
            v = disparity[y, x]
            if not np.isnan(v):
                out[y, x] = v
                continue
            n = 0
            for k in range(n_dirs):
                c = cand[k, y, x]
                if not np.isnan(c):
                    n = insert_sorted(buf, n, c)
            if n == 0:
                out[y, x] = np.nan
            elif occluded[y, x]:
                out[y, x] = row_fill[y, x]
            else:
                out[y, x] = buf[1] if n > 1 else buf[0]


def fill_occlusion_aware(disparity: np.ndarray, occluded: np.ndarray | None = None) -> np.ndarray:
    """Dense copy of ``disparity``: occluded holes get the row background fill, other holes the second-lowest of the
    nearest valid disparities in 8 directions. ``occluded`` (bool, H x W) marks the occluded pixels; None treats
    every hole as a mismatch. An all-NaN input stays all NaN.

    Parameters:
        disparity: (H, W) disparity map after the left-right check, NaN = invalid; not modified.
        occluded: optional (H, W) boolean map of the holes the check classed as occlusions
            (:func:`occlusion_mask`); None treats every hole as a mismatch.

    Returns:
        float32 (H, W) dense copy.
    """
    d = np.ascontiguousarray(disparity, np.float32)
    occ = np.zeros(d.shape, np.bool_) if occluded is None else np.ascontiguousarray(occluded, np.bool_)
    cand = np.empty((len(_DIRS), *d.shape), np.float32)
    _nearest_all(d, _DIRS, cand)
    out = np.empty_like(d)
    _choose(d, occ, cand, fill_background(d), out)
    return out


@njit(parallel=True, cache=True)
def _occlusions(disparity_left, disparity_right, tolerance, out):
    # its own pixel scan, like consistency._lr_check and bilateral._filter (why: consistency.py, above right_match)
    h, w = disparity_left.shape
    for y in prange(h):
        for x in range(w):
            d = disparity_left[y, x]
            if np.isnan(d):
                out[y, x] = False
                continue
            xr, dr = right_match(disparity_right, y, x, d)
            # a match left of the right image is seen by the left camera only
            out[y, x] = xr < 0 or ((not np.isnan(dr)) and dr > d + tolerance)


def occlusion_mask(disparity_left: np.ndarray, disparity_right: np.ndarray, *, tolerance: float = 1.0) -> np.ndarray:
    """True where the left winner is hidden from the right camera: d_R(x - d_L) > d_L + tolerance, or x - d_L < 0.

    ``disparity_left`` holds the (integer) winners before the left-right check invalidated them.

    Parameters:
        disparity_left: (H, W) integer winners of the left view, before the left-right check.
        disparity_right: (H, W) winners of the right view, indexed by right-image column.
        tolerance: the left-right check's ``max_diff``, px. Default 1.

    Returns:
        (H, W) bool, True where the left pixel fails the check because it is occluded.
    """
    out = np.empty(disparity_left.shape, np.bool_)
    _occlusions(np.ascontiguousarray(disparity_left, np.float32), np.ascontiguousarray(disparity_right, np.float32),
                float(tolerance), out)
    return out
