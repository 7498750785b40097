"""Segment-based plane fill: the invalid pixels of a colour segment take the plane fitted to its valid ones.

Colour segments are taken to be planes in disparity space, the assumption of the segment-based methods (Tao, Sawhney
& Kumar, ICCV 2001; Klaus, Sormann & Karner, "Segment-based stereo matching using belief propagation and a
self-adapting dissimilarity measure", ICPR 2006). The left view is cut into segments by Felzenszwalb &
Huttenlocher's graph method (IJCV 2004, ``skimage.segmentation.felzenszwalb``); in each segment S the plane
d = a x + b y + c is fitted to the valid disparities by least squares, then refitted ``iterations - 1`` times on
the pixels whose residual is under a threshold that halves down to ``trim`` px (..., 4, 2, 1 times ``trim``, so
that outliers cannot pull the first fit away from every inlier); the last fit solves

    min_{a,b,c} sum_{p in S, valid, |r_p| <= trim} (a x_p + b y_p + c - d_p)^2,

and the segment is trusted when at least ``min_inliers`` pixels and ``min_share`` of its area end up as inliers.
The NaN pixels of trusted segments get their segment's plane; the others stay NaN. Where a region is occluded in
the other view, its segment usually also holds visible pixels of the same surface, so the fill extrapolates that
surface in 2-D rather than along the row only (:mod:`stereodepth.refine.plane_fill`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import InvalidInputError
from ..images import to_float


def segments(image: np.ndarray, scale: float = 100.0, min_size: int = 50) -> np.ndarray:
    """Felzenszwalb-Huttenlocher segments of ``image`` (gray or colour on the 8-bit scale): int (H, W) labels 0..n-1.
    ``scale``: the larger, the larger the segments; ``min_size``: px."""
    from skimage.segmentation import felzenszwalb

    u8 = np.clip(np.round(to_float(image)), 0, 255).astype(np.uint8)
    labels = felzenszwalb(u8, scale=float(scale), sigma=0.8, min_size=int(min_size),
                          channel_axis=-1 if u8.ndim == 3 else None)
    return labels.astype(np.int64)


@njit(cache=True)
def _sums(labels, disparity, keep, planes, threshold, n):
    # one raster pass over the valid pixels: first (with threshold >= 0) the inliers of the previous planes, then
    # the count and the sums of x, y, d of the kept pixels of each segment
    h, w = disparity.shape
    count = np.zeros(n)
    sx, sy, sd = np.zeros(n), np.zeros(n), np.zeros(n)
    for y in range(h):
        for x in range(w):
            d = np.float64(disparity[y, x])
            if not np.isfinite(d):
                continue
            lab = labels[y, x]
            if threshold >= 0:
                keep[y, x] = abs(planes[lab, 0] * x + planes[lab, 1] * y + planes[lab, 2] - d) <= threshold
            if keep[y, x]:
                count[lab] += 1.0
                sx[lab] += x
                sy[lab] += y
                sd[lab] += d
    return count, sx, sy, sd


@njit(cache=True)
def _centred_sums(labels, disparity, keep, mx, my, md, n):
    # the second moments about each segment's mean (a well-conditioned 2 x 2 solve), same pixels in the same order
    h, w = disparity.shape
    out = np.zeros((5, n))
    for y in range(h):
        for x in range(w):
            d = np.float64(disparity[y, x])
            if not np.isfinite(d) or not keep[y, x]:
                continue
            lab = labels[y, x]
            cx, cy, cd = x - mx[lab], y - my[lab], d - md[lab]
            out[0, lab] += cx * cx
            out[1, lab] += cx * cy
            out[2, lab] += cy * cy
            out[3, lab] += cx * cd
            out[4, lab] += cy * cd
    return out


def fit_segment_planes(labels: np.ndarray, disparity: np.ndarray, *, trim: float = 1.0,
                       iterations: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Trimmed least-squares planes of the valid disparities of every segment.

    Returns ``planes`` ((n, 3) float64: a, b, c of d = a x + b y + c; NaN for a segment with under 3 inliers) and
    ``inliers`` ((n,) int64: the pixels of the last fit).
    """
    n = int(labels.max()) + 1
    lab = np.ascontiguousarray(labels, np.int64)
    disp = np.ascontiguousarray(disparity)
    keep = np.ones(disp.shape, np.bool_)
    planes = np.full((n, 3), np.nan)
    count = np.zeros(n)
    for it in range(iterations):
        threshold = -1.0 if it == 0 else trim * 2.0 ** (iterations - 1 - it)
        count, sx, sy, sd = _sums(lab, disp, keep, planes, threshold, n)
        safe = np.maximum(count, 1.0)
        mx, my, md = sx / safe, sy / safe, sd / safe
        sxx, sxy, syy, sxd, syd = _centred_sums(lab, disp, keep, mx, my, md, n)
        ridge = 1e-6 * safe  # a segment along one line gets the slope of least norm, not a singular solve
        det = (sxx + ridge) * (syy + ridge) - sxy * sxy
        a = ((syy + ridge) * sxd - sxy * syd) / det
        b = ((sxx + ridge) * syd - sxy * sxd) / det
        planes = np.stack([a, b, md - a * mx - b * my], axis=1)
        planes[count < 3] = np.nan
    return planes, count.astype(np.int64)


def segment_plane_fill(disparity: np.ndarray, image: np.ndarray, *, scale: float = 100.0, min_size: int = 50,
                       min_inliers: int = 50, min_share: float = 0.05, trim: float = 1.0,
                       iterations: int = 4) -> np.ndarray:
    """Fill the NaN pixels of ``disparity`` whose colour segment is well fitted by a plane (see the module).

    Args:
        disparity: float (H, W), NaN = invalid (not modified).
        image: the view ``disparity`` belongs to, (H, W) or (H, W, C) on the 8-bit scale.
        scale, min_size: segmentation (:func:`segments`).
        min_inliers, min_share: a segment is trusted with at least this many inlier pixels and this share of its
            area; trim (px) and iterations: the robust fit (:func:`fit_segment_planes`).
    Returns a float32 copy; pixels of untrusted segments stay NaN.
    """
    if not isinstance(disparity, np.ndarray) or disparity.ndim != 2:
        raise InvalidInputError(f"disparity must be a 2-D array, got {getattr(disparity, 'shape', None)}")
    if np.shape(image)[:2] != disparity.shape:
        raise InvalidInputError(f"image {np.shape(image)[:2]} and disparity {disparity.shape} differ in size")
    if not (scale > 0 and min_size >= 1 and min_inliers >= 3 and 0 <= min_share <= 1 and trim > 0
            and iterations >= 1):
        raise InvalidInputError("segment plane fill needs scale > 0, min_size >= 1, min_inliers >= 3, "
                                f"0 <= min_share <= 1, trim > 0 and iterations >= 1; got scale={scale!r}, "
                                f"min_size={min_size!r}, min_inliers={min_inliers!r}, min_share={min_share!r}, "
                                f"trim={trim!r}, iterations={iterations!r}")
    labels = segments(image, scale, min_size)
    planes, inliers = fit_segment_planes(labels, disparity, trim=trim, iterations=iterations)
    area = np.bincount(labels.ravel(), minlength=planes.shape[0])
    trusted = (inliers >= min_inliers) & (inliers >= min_share * area) & np.isfinite(planes[:, 2])
    out = np.array(disparity, np.float32, copy=True)
    hole = np.isnan(out) & trusted[labels]
    ys, xs = np.nonzero(hole)
    p = planes[labels[ys, xs]]
    out[ys, xs] = p[:, 0] * xs + p[:, 1] * ys + p[:, 2]
    return out
