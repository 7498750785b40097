"""Stereo confidence, and the fusion of a stereo disparity map with a monocular prior.

Stereo is metric where it matches and blind in textureless, reflective and occluded regions; a monocular network
sees everywhere but only up to scale (and shift). :func:`fuse_with_prior` keeps the stereo pixels it trusts, maps
the prior into disparity by a robust affine fit on them, fills every other pixel with the aligned prior, and blends
the two edge-aware along the seams.

Confidence (:func:`stereo_confidence`, after Hu & Mordohai, "A quantitative evaluation of confidence measures for
stereo vision", TPAMI 2012, doi:10.1109/TPAMI.2012.46) multiplies the measures it has, each mapped to [0, 1]:

- left-right consistency: the pixel survived the LR check (valid in a refined map) — 0 otherwise;
- uniqueness (peak ratio): 1 − c₁ / c₂ with c₁ the winning cost and c₂ the best cost more than one disparity away;
- curvature of the cost curve at the winner: c(d−1) + c(d+1) − 2 c(d), over its scene median;
- texture: the local standard deviation of the image, over ``texture_scale``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..cost.volume import CostVolume
from ..errors import InvalidInputError
from ..aggregate.guided_filter import guided_filter_slices
from ..filters import box_mean
from ..images import to_gray
from ..mono.alignment import Alignment, fit_scale_shift, fit_scale_shift_field


def _mean(data: np.ndarray, radius: int) -> np.ndarray:
    side = 2 * radius + 1
    return box_mean(data, (side, side))


def stereo_confidence(disparity: np.ndarray, left: np.ndarray, *, volume: CostVolume | None = None,
                      texture_radius: int = 3, texture_scale: float = 8.0) -> np.ndarray:
    """Per-pixel confidence in [0, 1] of a (refined) disparity map; 0 where it is NaN (see the module docstring).

    Parameters:
        disparity: (H, W) float32, NaN = invalid (e.g. rejected by the left-right check).
        left: the reference image (any dtype the pipeline accepts).
        volume: the optimizer's cost volume (lower = better); adds the uniqueness and curvature measures.
        texture_radius: half-side of the window of the texture measure (px).
        texture_scale: the local intensity std (8-bit units) at which texture confidence reaches 1 − 1/e.
    """
    if disparity.ndim != 2 or disparity.shape != left.shape[:2]:
        raise InvalidInputError(f"disparity {disparity.shape} and image {left.shape} must share (H, W)")
    valid = np.isfinite(disparity)
    gray = to_gray(left)
    var = np.maximum(_mean(gray * gray, texture_radius) - _mean(gray, texture_radius) ** 2, 0)
    conf = (1.0 - np.exp(-np.sqrt(var) / texture_scale)).astype(np.float32)
    if volume is not None:
        if volume.shape[:2] != disparity.shape:
            raise InvalidInputError(f"volume {volume.shape} does not match the disparity map {disparity.shape}")
        data = volume.data.astype(np.float32)
        n = data.shape[2]
        idx = np.clip(np.rint(np.where(valid, disparity, volume.d_min)).astype(np.int64) - volume.d_min, 0, n - 1)
        take = lambda i: np.take_along_axis(data, np.clip(i, 0, n - 1)[..., None], axis=2)[..., 0]  # noqa: E731
        best = take(idx)
        far = np.arange(n)[None, None, :]
        masked = np.where(np.abs(far - idx[..., None]) > 1, data, np.inf)
        second = masked.min(axis=2)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.isfinite(second) & (second > 0), 1.0 - best / second, 0.0)
        curvature = take(idx - 1) + take(idx + 1) - 2 * best
        scale = np.median(curvature[valid]) if valid.any() else 1.0
        scale = scale if scale > 0 else 1.0
        conf *= np.clip(ratio, 0, 1).astype(np.float32) * (1.0 - np.exp(-np.maximum(curvature, 0) / scale))
    conf[~valid] = 0
    return conf.astype(np.float32)


@dataclass(frozen=True)
class Fusion:
    """The fused disparity map and what went into it.

    Attributes:
        disparity: float32 (H, W), dense wherever the prior is finite.
        alignment: the affine map of the prior into disparity units, fitted on the trusted stereo pixels.
        trusted: boolean (H, W): the stereo pixels kept as they were.
    """

    disparity: np.ndarray
    alignment: Alignment
    trusted: np.ndarray


def fuse_with_prior(disparity: np.ndarray, prior: np.ndarray, left: np.ndarray, *,
                    prior_space: Literal["inverse_depth", "depth"] = "inverse_depth",
                    confidence: np.ndarray | None = None, threshold: float = 0.1, blend_radius: int = 2,
                    eps: float = 50.0, method: Literal["lsq", "irls", "ransac"] = "irls",
                    field_grid: tuple[int, int] | None = None) -> Fusion:
    """Fill the pixels stereo does not trust with the monocular prior aligned to the pixels it does.

    1. Trusted = finite stereo disparity (and ``confidence >= threshold`` when a confidence is given).
    2. The prior is mapped into disparity, ``a·p + b``, by a robust fit on the trusted pixels (``method``), or by a
       spatially varying fit on a ``field_grid`` of nodes (:func:`~stereodepth.mono.alignment.fit_scale_shift_field`).
    3. Holes take the aligned prior. Trusted pixels take ``w·stereo + (1 − w)·prior`` with w the guided-filtered
       trust mask (:func:`~stereodepth.aggregate.guided_filter.guided_filter_slices`, radius ``blend_radius``, guided by
       the image): 1 inside trusted regions, falling towards the
       holes along the image's edges, so that the seam follows the scene rather than the hole's outline and the
       unreliable stereo pixels that border a rejected region lean on the prior.

    Parameters:
        disparity: (H, W) stereo disparity, NaN = invalid.
        prior: (H, W) monocular prediction: relative inverse depth (``prior_space="inverse_depth"``, what relative
            models output) or depth (``"depth"``, metric models; it is inverted first).
        left: the reference image, the guide of the blend.
        confidence: optional (H, W) confidence (e.g. :func:`stereo_confidence`).
        threshold: the confidence below which a stereo pixel counts as a hole.
        blend_radius, eps: the guided filter's window half-side (px; 0 = no blend) and regularisation (8-bit
            intensity²).
        method: the robust fit of the prior onto the trusted disparities.
        field_grid: (rows, cols) of a spatially varying scale and shift instead of one global pair.

    Raises:
        InvalidInputError: shapes differ, or too few trusted stereo pixels to align the prior.
    """
    if disparity.shape != prior.shape or disparity.shape != left.shape[:2]:
        raise InvalidInputError(f"disparity {disparity.shape}, prior {prior.shape} and image {left.shape[:2]} "
                                "must have one (H, W)")
    if prior_space not in ("inverse_depth", "depth"):
        raise InvalidInputError(f"prior_space must be 'inverse_depth' or 'depth', got {prior_space!r}")
    p = np.asarray(prior, np.float64)
    if prior_space == "depth":
        with np.errstate(divide="ignore", invalid="ignore"):
            p = np.where(p > 0, 1.0 / p, np.nan)
    trusted = np.isfinite(disparity) & np.isfinite(p)
    if confidence is not None:
        if confidence.shape != disparity.shape:
            raise InvalidInputError(f"confidence {confidence.shape} must match the disparity {disparity.shape}")
        trusted &= confidence >= threshold
    alignment = fit_scale_shift(p, disparity, trusted, method=method)
    if field_grid is None:
        aligned = alignment.apply(p)
    else:
        scale, shift = fit_scale_shift_field(p, disparity, trusted, grid=field_grid)
        aligned = (scale * p + shift).astype(np.float32)
    stereo = np.where(trusted, disparity, 0).astype(np.float32)
    if blend_radius > 0:
        w = np.clip(guided_filter_slices(trusted.astype(np.float32)[:, :, None], to_gray(left), radius=blend_radius,
                                         eps=eps)[:, :, 0], 0, 1)
        fused = np.where(trusted, w * stereo + (1 - w) * aligned, aligned)
    else:
        fused = np.where(trusted, stereo, aligned)
    fused = fused.astype(np.float32)
    fused[~np.isfinite(p) & ~trusted] = np.nan
    return Fusion(fused, alignment, trusted)


#: The settings of the pipeline's ``[fuse]`` section and their defaults (``mono`` is required).
FUSE_SETTINGS = {"mono": None, "device": "cpu", "method": "irls", "blend_radius": 2, "eps": 50.0,
                 "confidence": False, "threshold": 0.1}

def check_fuse_settings(settings: dict) -> dict:
    """The ``[fuse]`` settings completed with their defaults; ConfigError for unknown keys or a missing model."""
    from ..errors import ConfigError

    if not isinstance(settings, dict):
        raise ConfigError(f"[fuse] must be a table of settings, got {settings!r}")
    unknown = set(settings) - set(FUSE_SETTINGS)
    if unknown:
        raise ConfigError(f"unknown [fuse] setting(s) {', '.join(sorted(unknown))}; expected "
                          f"{', '.join(FUSE_SETTINGS)}")
    if not isinstance(settings.get("mono"), str) or not settings["mono"]:
        raise ConfigError("[fuse] needs mono = \"<model folder or hub id>\" (the monocular network to fuse with)")
    if settings.get("method", "irls") not in ("lsq", "irls", "ransac"):
        raise ConfigError(f"[fuse] method must be lsq, irls or ransac, got {settings['method']!r}")
    return {**FUSE_SETTINGS, **settings}


def fuse_in_pipeline(settings: dict, disparity: np.ndarray, image: np.ndarray, prior: np.ndarray,
                     prior_space: Literal["inverse_depth", "depth"], volume: CostVolume | None = None) -> np.ndarray:
    """The pipeline's ``[fuse]`` step: optionally weigh stereo by :func:`stereo_confidence`, and return
    :func:`fuse_with_prior`'s disparity. ``prior`` (at the image's size, in ``prior_space``) is an input: the
    pipeline obtains it from :data:`stereodepth.registry.priors` (the monocular network named by the settings)."""
    s = check_fuse_settings(settings)
    confidence = stereo_confidence(disparity, image, volume=volume) if s["confidence"] else None
    return fuse_with_prior(disparity, prior, image, prior_space=prior_space, confidence=confidence,
                           threshold=s["threshold"], blend_radius=int(s["blend_radius"]), eps=float(s["eps"]),
                           method=s["method"]).disparity
