"""Depth from focus: the focus distance at which each pixel is sharpest, interpolated between the slices.

Steps (Nayar & Nakagawa, "Shape from focus", TPAMI 1994, with the edge-aware volume filtering of cost-volume
stereo):

1. a focus measure per slice, in a window (:func:`stereodepth.focus.measures.focus_volume`), slices ordered by
   their inverse focus distance u = 1/s;
2. optionally, every slice of that volume smoothed by the guided filter (He, Sun & Tang, TPAMI 2013;
   :func:`stereodepth.aggregate.guided_filter.guided_filter_slices`) with the
   sharpest-slice image as guide, so that a weakly textured pixel takes the focus evidence of the textured pixels
   of its own surface and not of the surface beside it (``radius`` > 0);
3. each pixel's focus curve smoothed along the slices by a Gaussian of ``curve_sigma`` slices (S/10 unless
   told); the peak: the slice k of largest measure, then a **Gaussian through the three measures around it**: ln F is a
   parabola in u, so with the divided differences d₁ = (y₁ − y₀)/(u₁ − u₀), c = ((y₂ − y₁)/(u₂ − u₁) − d₁)/(u₂ − u₀)
   of y = ln F the peak is u* = (u₀ + u₁)/2 − d₁/(2c) (Nayar & Nakagawa's formula when the slices are evenly
   spaced), clamped to [u₀, u₂], and depth Z = 1/u*.

   The fit is done in **inverse distance** because the blur of a point at depth Z, in the reference slice's
   pixels, is A v_ref |1/s − 1/Z| / p (:mod:`stereodepth.focus.lens`): the measure falls off symmetrically about
   u = 1/Z, as the Gaussian assumes; in s it would be skewed (slower behind the focus plane than in front);
4. the all-in-focus image takes each pixel from its sharpest slice;
5. the confidence from the peak's shape: 1 − mean(F)/F_peak, 0 for a flat curve (no texture: every slice looks
   alike) and near 1 for a sharp isolated peak. Pixels below ``min_confidence``, with no curvature (c ≥ 0) or whose
   peak sits on the first or last slice with ``edge_peaks="invalid"`` are NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..aggregate.guided_filter import guided_filter_slices
from ..errors import InvalidInputError
from .measures import MEASURES, Measure, focus_volume
from .stack import check_stack

Interpolation = Literal["gaussian", "none"]


@dataclass(frozen=True)
class FocusResult:
    """What depth from focus returns.

    Attributes:
        depth: (H, W) float32 z-depth in the unit of the focus distances, NaN = no depth.
        all_in_focus: each pixel from its sharpest slice, the stack's dtype as float32 on its scale.
        confidence: (H, W) float32 in [0, 1] (see the module docstring).
        index: (H, W) int, the sharpest slice, in the order the stack was given.
    """

    depth: np.ndarray
    all_in_focus: np.ndarray
    confidence: np.ndarray
    index: np.ndarray


def gaussian_peak(volume: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Gaussian-interpolated peak of each pixel's curve ``volume[y, x, :]`` over increasing ``positions``.

    Returns (peak position, argmax index, curvature c of ln F; c < 0 for a real peak, NaN at the first and last
    slice where no three-point fit exists: the peak position is then that slice's).

    Example:
        >>> u = np.array([0.0, 1.0, 2.0, 3.0])
        >>> f = np.exp(-(u - 1.3) ** 2 / 2.0)[None, None, :]           # a Gaussian peaking at 1.3
        >>> peak, index, curvature = gaussian_peak(f, u)
        >>> round(float(peak[0, 0]), 6)
        1.3
    """
    f = np.asarray(volume, np.float64)
    u = np.asarray(positions, np.float64)
    s = u.size
    k = np.argmax(f, axis=2)
    peak = u[k]
    curv = np.full(k.shape, np.nan)
    if s < 3:
        return peak, k, curv
    inner = (k > 0) & (k < s - 1)
    kc = np.clip(k, 1, s - 2)
    tiny = 1e-12 * max(float(np.max(f)), 1e-30)
    y0, y1, y2 = (np.log(np.maximum(np.take_along_axis(f, (kc + o)[..., None], 2)[..., 0], tiny)) for o in (-1, 0, 1))
    u0, u1, u2 = u[kc - 1], u[kc], u[kc + 1]
    d1 = (y1 - y0) / (u1 - u0)
    c = ((y2 - y1) / (u2 - u1) - d1) / (u2 - u0)
    ok = inner & (c < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        fitted = np.clip((u0 + u1) / 2.0 - d1 / (2.0 * c), u0, u2)
    peak = np.where(ok, fitted, peak)
    curv = np.where(inner, c, np.nan)
    return peak, k, curv


def _gather(stack: np.ndarray, index: np.ndarray) -> np.ndarray:
    idx = index[None, :, :, None] if stack.ndim == 4 else index[None]
    return np.take_along_axis(stack, idx, axis=0)[0]


def depth_from_focus(stack: np.ndarray, focus_distances: np.ndarray, *, measure: Measure = "sml", window: int = 5,
                     interpolation: Interpolation = "gaussian", radius: int = 8, eps: float = 100.0,
                     curve_sigma: float | None = None, warps: np.ndarray | None = None,
                     min_confidence: float = 0.0, edge_peaks: Literal["keep", "invalid"] = "keep") -> FocusResult:
    """Depth, all-in-focus image and confidence from an aligned focal stack (see the module docstring).

    Parameters:
        stack: (S, H, W) or (S, H, W, 3) slices, aligned to one scale, or as taken with their ``warps``.
        focus_distances: (S,) the distance each slice is focused at (> 0, distinct), in the unit of the result.
        measure: ``"sml"`` (sum-modified-Laplacian), ``"tenengrad"`` or ``"varlap"``.
        window: odd side of the measure's window, px. Default 5 (with ``radius`` 8: the settings of
            benchmarks/focus.py, chosen on one Middlebury scene).
        interpolation: ``"gaussian"`` (three-point fit in 1/s) or ``"none"`` (the sharpest slice's distance).
        radius: radius of the guided filter over the focus volume; 0 = none. Default 8. eps: its regulariser
            (8-bit² units). Default 100.
        curve_sigma: σ, in slices, of a Gaussian smoothing each pixel's focus curve along the slices before the
            peak search (noise on densely sampled stacks, where neighbouring slices differ by a fraction of a pixel
            of blur); default None = S / 10 (chosen on the benchmark's tuning scenes); 0 = none.
        warps: optional (S, 2, 3) warps onto the reference grid (:func:`stereodepth.focus.align.align_stack`'s): the
            measure is computed on each slice as taken, then warped, so that resampling (which softens an image)
            does not make the one unwarped slice look sharpest; the all-in-focus image is made of warped slices.
        min_confidence: pixels of lower confidence are NaN. Default 0 (only curve-less pixels are NaN).
        edge_peaks: ``"keep"`` a peak on the first or last slice at that slice's distance, or mark it ``"invalid"``.

    Returns:
        :class:`FocusResult`.

    Example:
        >>> from stereodepth.focus.lens import ThinLens
        >>> from stereodepth.focus.render import render_focal_stack
        >>> img = np.random.default_rng(1).uniform(0, 255, (48, 48)).astype(np.float32)
        >>> s = np.linspace(900.0, 1100.0, 9)                       # slices 25 mm apart
        >>> stack = render_focal_stack(img, np.full((48, 48), 1010.0), s, ThinLens(50.0, 1.4, 0.01))
        >>> z = depth_from_focus(stack, s, window=7).depth
        >>> bool(abs(float(np.median(z)) - 1010.0) < 5.0)             # between the slices at 1000 and 1025
        True
    """
    stack, s = check_stack(stack, focus_distances)
    if measure not in MEASURES:
        raise InvalidInputError(f"unknown focus measure {measure!r}; use one of {', '.join(MEASURES)}")
    if interpolation not in ("gaussian", "none"):
        raise InvalidInputError(f"interpolation must be 'gaussian' or 'none', got {interpolation!r}")
    if edge_peaks not in ("keep", "invalid"):
        raise InvalidInputError(f"edge_peaks must be 'keep' or 'invalid', got {edge_peaks!r}")
    if isinstance(radius, bool) or not isinstance(radius, (int, np.integer)) or radius < 0:
        raise InvalidInputError(f"radius must be an integer >= 0, got {radius!r}")
    if not (np.isfinite(eps) and eps > 0):
        raise InvalidInputError(f"eps must be a number > 0, got {eps!r}")
    if curve_sigma is not None and not (np.isfinite(curve_sigma) and curve_sigma >= 0):
        raise InvalidInputError(f"curve_sigma must be a number >= 0 (slices) or None, got {curve_sigma!r}")
    if not 0.0 <= min_confidence <= 1.0:
        raise InvalidInputError(f"min_confidence must lie in [0, 1], got {min_confidence!r}")
    if warps is not None:
        warps = np.asarray(warps, np.float64)
        if warps.shape != (s.size, 2, 3) or not np.isfinite(warps).all():
            raise InvalidInputError(f"warps must be finite, shape ({s.size}, 2, 3), got {warps.shape}")
    order = np.argsort(1.0 / s)
    u = 1.0 / s[order]
    volume = focus_volume(stack[order], measure=measure, window=window)
    if warps is not None:
        from .align import warp_slice

        for j, i in enumerate(order):
            volume[:, :, j] = warp_slice(volume[:, :, j], warps[i])
        stack = np.stack([warp_slice(stack[i], warps[i]) for i in range(s.size)])
    if radius > 0:
        guide = _gather(stack[order], np.argmax(volume, axis=2))
        guide = guide.mean(axis=2) if guide.ndim == 3 else guide
        volume = np.maximum(guided_filter_slices(volume, guide, radius=radius, eps=eps), np.float32(0))
    if curve_sigma is None:
        curve_sigma = u.size / 10.0
    if curve_sigma > 0:
        from scipy.ndimage import gaussian_filter1d

        volume = gaussian_filter1d(volume, float(curve_sigma), axis=2, mode="nearest")
    peak, k, curv = gaussian_peak(volume, u)
    if interpolation == "none":
        peak = u[k]
    f_peak = np.take_along_axis(volume, k[..., None], 2)[..., 0].astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        confidence = np.where(f_peak > 0, 1.0 - volume.mean(axis=2, dtype=np.float64) / f_peak, 0.0)
    valid = (confidence >= min_confidence) & (f_peak > 0) & ~(curv >= 0)
    if edge_peaks == "invalid":
        valid &= (k > 0) & (k < u.size - 1)
    depth = np.where(valid, 1.0 / peak, np.nan).astype(np.float32)
    index = order[k]
    aif = _gather(stack, index).astype(np.float32)
    return FocusResult(depth, aif, confidence.astype(np.float32), index)
