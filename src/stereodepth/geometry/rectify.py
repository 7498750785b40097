"""From a raw pair to a rectified pair, by any of the five methods, with its error and disparity range.

``rectify_pair`` matches features on the raw images (``features.match_features``), keeps the matches consistent
with one epipolar geometry (RANSAC on the Sampson distance; on undistorted pixels when the rig is known), then
rectifies with the rig (Fusiello, Bouguet) or with F and the matches (Hartley, Loop-Zhang, polar). Without a rig
and without a method, an epipole inside the images (or within 5 % of their size of the border: forward motion)
picks polar, any other pair Loop-Zhang. The inlier matches, carried through the rectification, give the residual
vertical error and the disparity search bound ``ndisp``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import InvalidInputError
from ..images import validate_same_size
from .features import match_features
from .rectification import Rectification
from .rectification_metrics import VerticalError, vertical_error
from .rectify_calibrated import bouguet, fusiello
from .rectify_polar import PolarRectification, epipole_inside, polar
from .rectify_uncalibrated import hartley, loop_zhang
from .rig import StereoRig
from .fundamental_quasi_euclidean import quasi_euclidean_fundamental
from .robust import estimate_fundamental

CALIBRATED = ("fusiello", "bouguet")
UNCALIBRATED = ("hartley", "loop-zhang", "polar")
METHODS = CALIBRATED + UNCALIBRATED


@dataclass(frozen=True)
class RectifiedPair:
    """The rectified images, their geometry, the inlier matches (raw pixels), their |Δy| and the ``ndisp`` bound."""

    left: np.ndarray
    right: np.ndarray
    rectification: Rectification | PolarRectification
    pts1: np.ndarray
    pts2: np.ndarray
    F: np.ndarray | None
    error: VerticalError | None
    ndisp: int


def disparity_bound(rect: Rectification, pts1: np.ndarray, pts2: np.ndarray, width: int) -> int:
    """A search bound for ``match``: 1.1 x the 99.5th percentile of the matches' disparities, rounded up to a
    multiple of 16, at least 16 and below the image width (a quarter of the width without matches)."""
    fallback = max(16, int(np.ceil(width / 4 / 16)) * 16)
    if len(pts1) == 0:
        return min(fallback, width - 1)
    q1, q2 = rect.points(pts1, pts2)
    d = q1[:, 0] - q2[:, 0]
    d = d[np.isfinite(d)]
    if d.size == 0:
        return min(fallback, width - 1)
    bound = max(16, int(np.ceil(1.1 * float(np.percentile(d, 99.5)) / 16)) * 16)
    return int(min(bound, (width - 1) // 16 * 16))


def rectification_fundamental(F: np.ndarray, pts1: np.ndarray, pts2: np.ndarray, size: tuple[int, int], *,
                              threshold: float = 1.0, keep: float = 0.9
                              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The F an uncalibrated rectification uses: the quasi-Euclidean refit of the RANSAC inliers
    (``fundamental_quasi_euclidean``), whose epipoles a near-planar scene cannot throw far off, when it keeps at
    least ``keep`` of them within ``threshold`` px; else the free F (non-square pixels, a cropped image).
    Returns (F, inlier pts1, inlier pts2)."""
    if len(pts1) < 6:
        return F, pts1, pts2
    fit = quasi_euclidean_fundamental(pts1, pts2, size, threshold=threshold)
    if fit.inliers.sum() >= keep * len(pts1):
        return fit.F, pts1[fit.inliers], pts2[fit.inliers]
    return F, pts1, pts2


def rectify_pair(left: np.ndarray, right: np.ndarray, rig: StereoRig | None = None, *,
                 method: Literal["fusiello", "bouguet", "hartley", "loop-zhang", "polar"] | None = None,
                 detector: Literal["sift", "orb"] = "sift", threshold: float = 1.0, seed: int = 0) -> RectifiedPair:
    """Rectify a raw pair (RGB or gray arrays of equal size).

    With ``rig``: ``method`` is "fusiello" (default) or "bouguet". Without: "loop-zhang", "hartley" or "polar"
    (at least 8 matches); the default is polar when an epipole lies inside the images (``epipole_inside``),
    else loop-zhang. ``threshold``: the RANSAC Sampson distance in pixels.
    """
    validate_same_size(left, right)
    size = (left.shape[1], left.shape[0])
    auto = method is None
    method = method or ("fusiello" if rig is not None else "loop-zhang")
    if method not in METHODS:
        raise InvalidInputError(f"unknown rectification method {method!r}; choose one of {', '.join(METHODS)}")
    if rig is None and method in CALIBRATED:
        raise InvalidInputError(
            f"method {method!r} needs a calibrated rig (--rig); without one use hartley, loop-zhang or polar")
    if rig is not None and method in UNCALIBRATED:
        raise InvalidInputError(
            f"method {method!r} is for uncalibrated pairs (--uncalibrated); with a rig use fusiello or bouguet")
    if rig is not None and rig.size is not None and rig.size != size:
        raise InvalidInputError(
            f"the images are {size[0]}x{size[1]} but the rig was calibrated at {rig.size[0]}x{rig.size[1]}")

    pts1, pts2 = match_features(left, right, detector=detector)
    F = None
    if len(pts1) >= 8:
        if rig is not None:
            u1, u2 = rig.left.undistort_pixels(pts1), rig.right.undistort_pixels(pts2)
        else:
            u1, u2 = pts1, pts2
        est = estimate_fundamental(u1, u2, threshold=threshold, seed=seed)
        pts1, pts2 = pts1[est.inliers], pts2[est.inliers]
        F = est.F if rig is None else rig.F
        if rig is None:
            F, pts1, pts2 = rectification_fundamental(est.F, pts1, pts2, size, threshold=threshold)
    elif rig is None:
        raise InvalidInputError(
            f"only {len(pts1)} feature matches between the images; uncalibrated rectification needs at least 8. "
            f"Use images with more texture and overlap, or calibrate the rig")
    else:
        pts1, pts2 = np.zeros((0, 2)), np.zeros((0, 2))

    if auto and rig is None and epipole_inside(F, size):
        method = "polar"
    if method == "fusiello":
        rect = fusiello(rig, size=size)
    elif method == "bouguet":
        rect = bouguet(rig, size=size)
    elif method == "hartley":
        rect = hartley(F, pts1, pts2, size)
    elif method == "polar":
        rect = polar(F, pts1, pts2, size)
    else:
        rect = loop_zhang(F, pts1, pts2, size)
    out_left, out_right = rect.warp(left, right)
    error = vertical_error(rect, pts1, pts2) if len(pts1) else None
    return RectifiedPair(out_left, out_right, rect, pts1, pts2, F, error,
                         disparity_bound(rect, pts1, pts2, rect.size[0]))
