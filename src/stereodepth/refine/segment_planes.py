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


def fit_segment_planes(labels: np.ndarray, disparity: np.ndarray, *, trim: float = 1.0,
                       iterations: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Trimmed least-squares planes of the valid disparities of every segment.

    Returns ``planes`` ((n, 3) float64: a, b, c of d = a x + b y + c; NaN for a segment with under 3 inliers) and
    ``inliers`` ((n,) int64: the pixels of the last fit).
    """
    n = int(labels.max()) + 1
    h, w = disparity.shape
    yy, xx = np.mgrid[0:h, 0:w]
    ok = np.isfinite(disparity)
    lab, x, y, d = labels[ok], xx[ok].astype(np.float64), yy[ok].astype(np.float64), disparity[ok].astype(np.float64)
    keep = np.ones(d.shape, np.float64)
    planes = np.full((n, 3), np.nan)
    count = np.zeros(n)
    for it in range(iterations):
        count = np.bincount(lab, keep, n)
        safe = np.maximum(count, 1.0)
        mx, my, md = (np.bincount(lab, keep * v, n) / safe for v in (x, y, d))
        cx, cy, cd = x - mx[lab], y - my[lab], d - md[lab]  # centred, for a well-conditioned 2 x 2 solve
        sxx, sxy, syy = (np.bincount(lab, keep * u * v, n) for u, v in ((cx, cx), (cx, cy), (cy, cy)))
        sxd, syd = np.bincount(lab, keep * cx * cd, n), np.bincount(lab, keep * cy * cd, n)
        ridge = 1e-6 * safe  # a segment along one line gets the slope of least norm, not a singular solve
        det = (sxx + ridge) * (syy + ridge) - sxy * sxy
        a = ((syy + ridge) * sxd - sxy * syd) / det
        b = ((sxx + ridge) * syd - sxy * sxd) / det
        planes = np.stack([a, b, md - a * mx - b * my], axis=1)
        planes[count < 3] = np.nan
        if it < iterations - 1:
            residual = np.abs(planes[lab, 0] * x + planes[lab, 1] * y + planes[lab, 2] - d)
            keep = (residual <= trim * 2.0 ** (iterations - 2 - it)).astype(np.float64)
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
