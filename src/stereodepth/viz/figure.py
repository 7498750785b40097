"""The side-by-side figure of stereo papers: the left image, the disparity (or depth) map with a labelled colour
bar, and, given ground truth, the error map with its own colour bar and the share of pixels off by more than the threshold or missing.

Drawn with OpenCV into a uint8 RGB array (no plotting library): disparities on Turbo (Mikhailov 2019, near = red),
absolute errors ``|d - d_gt|`` on Inferno (perceptually uniform, black = no error) clipped at ``max_error``; pixels
without ground truth are light gray, pixels with ground truth but no estimate blue (they count as bad, as in the
Middlebury evaluation).

Example::

    from stereodepth.viz.figure import match_figure, write_figure
    write_figure("fig.png", match_figure(left, disp, gt, vmin=0, vmax=64))
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from ..errors import InvalidInputError
from ..io.images import write_image
from . import MISSING_COLOR, colorize_disparity, thumbnail

NO_GT_FIGURE_COLOR = (200, 200, 200)
BACKGROUND = 255
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _text(canvas: np.ndarray, text: str, x: int, y: int, scale: float, align: str = "left") -> None:
    (w, _), _ = cv2.getTextSize(text, FONT, scale, 1)
    x0 = x - w // 2 if align == "center" else (x - w if align == "right" else x)
    cv2.putText(canvas, text, (int(x0), int(y)), FONT, scale, (0, 0, 0), 1, cv2.LINE_AA)


def _ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    """About ``n`` round tick values within [lo, hi] (steps of 1, 2 or 5 times a power of ten)."""
    if not hi > lo:
        return [lo]
    raw = (hi - lo) / max(n - 1, 1)
    power = 10.0 ** np.floor(np.log10(raw))
    step = next(m * power for m in (1, 2, 5, 10) if m * power >= raw)
    first = np.ceil(lo / step) * step
    return [float(v) for v in np.arange(first, hi + step * 1e-9, step)]


def colour_bar(width: int, lo: float, hi: float, label: str, colormap: int = cv2.COLORMAP_TURBO,
               reverse: bool = False) -> np.ndarray:
    """A horizontal colour bar ``width`` px wide from ``lo`` (left) to ``hi`` (right), with ticks and ``label``.

    ``reverse`` runs the colour map from its top end at the left (depth: near = red on the left would need it)."""
    scale = max(0.35, min(0.6, width / 900))
    bar_h, pad = max(10, width // 40), max(4, width // 80)
    text_h = int(22 * scale / 0.5)
    margin = max(20, width // 16)
    inner = max(2, width - 2 * margin)
    out = np.full((pad + bar_h + 4 + text_h * 2 + pad, width, 3), BACKGROUND, np.uint8)
    level = np.linspace(0, 255, inner)
    if reverse:
        level = level[::-1]
    strip = cv2.applyColorMap(np.round(level).astype(np.uint8)[None, :], colormap)
    out[pad:pad + bar_h, margin:margin + inner] = cv2.cvtColor(strip, cv2.COLOR_BGR2RGB)[0][None, :, :]
    y_tick = pad + bar_h
    for v in _ticks(lo, hi):
        x = margin + int(round((v - lo) / (hi - lo) * (inner - 1))) if hi > lo else margin
        out[y_tick:y_tick + 4, max(0, x):x + 1] = 0
        _text(out, f"{v:g}", x, y_tick + 4 + text_h - 4, scale, "center")
    _text(out, label, width // 2, y_tick + 4 + 2 * text_h - 2, scale, "center")
    return out


def _titled(panel: np.ndarray, title: str, below: np.ndarray | None, width: int) -> np.ndarray:
    scale = max(0.4, min(0.7, width / 800))
    title_h = int(30 * scale / 0.5)
    parts = [np.full((title_h, width, 3), BACKGROUND, np.uint8)]
    _text(parts[0], title, width // 2, title_h - title_h // 4, scale, "center")
    pad = np.full((panel.shape[0], width, 3), BACKGROUND, np.uint8)
    pad[:, :panel.shape[1]] = panel
    parts.append(pad)
    if below is not None:
        parts.append(below)
    return np.concatenate(parts, axis=0)


def error_image(disparity: np.ndarray, gt: np.ndarray, max_error: float) -> np.ndarray:
    """``|disparity - gt|`` on Inferno over [0, max_error] (clipped), no GT light gray, no estimate blue; RGB."""
    d, g = np.asarray(disparity, np.float64), np.asarray(gt, np.float64)
    if d.shape != g.shape:
        raise InvalidInputError(f"disparity {d.shape} and ground truth {g.shape} differ in shape")
    if not max_error > 0:
        raise InvalidInputError(f"max_error must be > 0, got {max_error}")
    has_gt, has_d = np.isfinite(g), np.isfinite(d)
    err = np.abs(np.where(has_gt & has_d, d - g, 0.0))
    level = np.floor(np.clip(err / max_error, 0, 1) * 255 + 0.5).astype(np.uint8)
    out = cv2.cvtColor(cv2.applyColorMap(level, cv2.COLORMAP_INFERNO), cv2.COLOR_BGR2RGB)
    out[has_gt & ~has_d] = MISSING_COLOR
    out[~has_gt] = NO_GT_FIGURE_COLOR
    return out


def bad_rate(disparity: np.ndarray, gt: np.ndarray, threshold: float) -> float:
    """Percent of GT pixels whose estimate is missing or off by more than ``threshold`` px (Middlebury's totbadN:
    its badN leaves the missing ones out)."""
    d, g = np.asarray(disparity, np.float64), np.asarray(gt, np.float64)
    has_gt = np.isfinite(g)
    if not has_gt.any():
        return float("nan")
    bad = ~np.isfinite(d) | (np.abs(np.where(np.isfinite(d), d, 0.0) - g) > threshold)
    return 100.0 * float((bad & has_gt).sum()) / float(has_gt.sum())


def match_figure(left: np.ndarray, disparity: np.ndarray, gt: np.ndarray | None = None, *,
                 vmin: float | None = None, vmax: float | None = None, threshold: float = 2.0,
                 max_error: float | None = None, panel_width: int = 480) -> np.ndarray:
    """Left image | disparity with colour bar [| error map with colour bar and bad-``threshold`` rate]; RGB.

    ``vmin``/``vmax`` fix the disparity colours (default: the GT's finite range, else the estimate's);
    ``max_error`` the top of the error scale (default ``4 * threshold``); the error panel's title gives
    :func:`bad_rate`. Panels are shrunk to ``panel_width``."""
    disparity = np.asarray(disparity, np.float32)
    if disparity.ndim != 2 or np.asarray(left).shape[:2] != disparity.shape:
        raise InvalidInputError(f"left image {np.asarray(left).shape[:2]} and disparity {disparity.shape} differ")
    ref = gt if gt is not None and np.isfinite(gt).any() else disparity
    finite = ref[np.isfinite(ref)]
    lo = float(vmin) if vmin is not None else (float(finite.min()) if finite.size else 0.0)
    hi = float(vmax) if vmax is not None else (float(finite.max()) if finite.size else lo + 1.0)
    hi = hi if hi > lo else lo + 1.0
    width = min(panel_width, disparity.shape[1])
    panels = [_titled(thumbnail(left, max_width=width), "left image", None, width),
              _titled(thumbnail(colorize_disparity(disparity, vmin=lo, vmax=hi), max_width=width),
                      f"disparity ({100.0 * float(np.isfinite(disparity).mean()):.1f}% valid)",
                      colour_bar(width, lo, hi, "disparity (px)"), width)]
    if gt is not None:
        top = float(max_error) if max_error is not None else 4.0 * threshold
        rate = bad_rate(disparity, gt, threshold)
        panels.append(_titled(thumbnail(error_image(disparity, gt, top), max_width=width),
                              f"|error|: {rate:.2f}% off by > {threshold:g} px or missing",
                              colour_bar(width, 0.0, top, "|d - gt| (px); blue: no estimate, gray: no GT",
                                         cv2.COLORMAP_INFERNO), width))
    return _row(panels)


def depth_figure(image: np.ndarray, depth: np.ndarray, unit: str = "scene units", title: str = "",
                 panel_width: int = 480) -> np.ndarray:
    """Image | z-depth map (Turbo, near = red, 1-99 % range) with its colour bar in ``unit``; RGB."""
    depth = np.asarray(depth, np.float64)
    valid = depth[np.isfinite(depth) & (depth > 0)]
    lo, hi = (np.percentile(valid, [1, 99]).tolist() if valid.size else (0.0, 1.0))
    hi = hi if hi > lo else lo + 1.0
    z = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
    width = min(panel_width, depth.shape[1])
    rgb = colorize_disparity(-z, vmin=-hi, vmax=-lo)  # near = red, as disparity maps
    return _row([_titled(thumbnail(image, max_width=width), title or "image", None, width),
                 _titled(thumbnail(rgb, max_width=width),
                         f"depth ({100.0 * valid.size / depth.size:.1f}% with depth)",
                         colour_bar(width, lo, hi, f"depth ({unit})", reverse=True), width)])


def _row(panels: list[np.ndarray], gap: int = 8) -> np.ndarray:
    height = max(p.shape[0] for p in panels)
    width = sum(p.shape[1] for p in panels) + gap * (len(panels) + 1)
    out = np.full((height + 2 * gap, width, 3), BACKGROUND, np.uint8)
    x = gap
    for p in panels:
        out[gap:gap + p.shape[0], x:x + p.shape[1]] = p
        x += p.shape[1] + gap
    return out


def write_figure(path: str | os.PathLike, figure: np.ndarray) -> Path:
    """Write a figure (PNG by extension) atomically."""
    return write_image(path, figure)
