"""How good and how distorting a rectification is.

Rectification error: the residual vertical disparity |y₁ − y₂| of inlier matches after rectification (0 for a
perfect one); mean, median and max in pixels.

Distortion, per view (Mallon & Whelan 2005, "Projective rectification from the fundamental matrix"): warp the
midpoints a, b, c, d of the top, right, bottom and left edges and the corners of the source frame;

- orthogonality: the angle in degrees between the warped midlines b − d and c − a (90 ideal);
- aspect ratio: the ratio of the lengths of the two warped diagonals (1 ideal);
- empty fraction: share of the rectified frame that samples outside the source (black borders);
- lost fraction: share of the source pixels that land outside the rectified frame (cropped content).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

from .rectification import Rectification, ViewWarp


# VerticalError and Distortion are alike in shape only: two records of different figures (of the pair, of one
# view), each a few fields and their as_dict for reports.
@dataclass(frozen=True)
class VerticalError:
    """|Δy| statistics (px) over ``count`` matches."""

    mean: float
    median: float
    max: float
    count: int

    def as_dict(self) -> dict:
        return asdict(self)


# alike in shape only to VerticalError (see above it)
@dataclass(frozen=True)
class Distortion:
    """One view's distortion figures (see the module docstring)."""

    orthogonality: float
    aspect_ratio: float
    empty_fraction: float
    lost_fraction: float

    def as_dict(self) -> dict:
        return asdict(self)


def vertical_error(rect: Rectification, pts1: npt.ArrayLike, pts2: npt.ArrayLike) -> VerticalError:
    """Residual vertical disparity of the matches pts1 <-> pts2 (source pixels) after ``rect``."""
    q1, q2 = rect.points(pts1, pts2)
    return vertical_error_rectified(q1, q2)


def vertical_error_rectified(q1, q2) -> VerticalError:
    """|Δy| statistics of matches already in rectified coordinates."""
    dy = np.abs(np.asarray(q1, dtype=np.float64)[:, 1] - np.asarray(q2, dtype=np.float64)[:, 1])
    dy = dy[np.isfinite(dy)]
    if dy.size == 0:
        return VerticalError(float("nan"), float("nan"), float("nan"), 0)
    return VerticalError(float(dy.mean()), float(np.median(dy)), float(dy.max()), int(dy.size))


def frame_points(size: tuple[int, int]) -> np.ndarray:
    """The 8 source points the shape figures use: the midpoints a, b, c, d of the top, right, bottom and left
    edges, then the corners (top-left, top-right, bottom-right, bottom-left) of a ``size`` (w, h) frame."""
    w, h = size
    return np.array([[(w - 1) / 2, 0], [w - 1, (h - 1) / 2], [(w - 1) / 2, h - 1], [0, (h - 1) / 2],
                     [0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1.0]])


def frame_shape(warped: np.ndarray) -> tuple[float, float]:
    """(orthogonality in degrees, aspect ratio) of the warped :func:`frame_points` (8 x 2): the angle between the
    midlines b − d and c − a, and the ratio of the diagonals |k₀ − k₂| / |k₁ − k₃| (Mallon & Whelan 2005)."""
    a, b, c, d = warped[:4]
    x, y = b - d, c - a
    cosang = np.dot(x, y) / (np.linalg.norm(x) * np.linalg.norm(y))
    orth = float(np.degrees(np.arccos(np.clip(cosang, -1, 1))))
    k = warped[4:]
    return orth, float(np.linalg.norm(k[0] - k[2]) / np.linalg.norm(k[1] - k[3]))


def view_distortion(view: ViewWarp, size_out: tuple[int, int], step: int = 4) -> Distortion:
    """Distortion figures of one view warped into a ``size_out`` frame (area fractions on a grid of ``step`` px)."""
    w, h = view.camera.size
    orth, aspect = frame_shape(view.points(frame_points((w, h))))

    wo, ho = size_out
    gx, gy = np.meshgrid(np.arange(0, wo, step), np.arange(0, ho, step))
    mx, my = view.maps(size_out)
    sx, sy = mx[gy, gx], my[gy, gx]
    empty = float(np.mean(~((sx >= 0) & (sx <= w - 1) & (sy >= 0) & (sy <= h - 1))))
    ux, uy = np.meshgrid(np.arange(0, w, step, dtype=np.float64), np.arange(0, h, step, dtype=np.float64))
    q = view.points(np.column_stack([ux.ravel(), uy.ravel()]))
    inside = np.isfinite(q).all(1) & (q[:, 0] >= 0) & (q[:, 0] <= wo - 1) & (q[:, 1] >= 0) & (q[:, 1] <= ho - 1)
    return Distortion(orth, aspect, empty, float(1 - inside.mean()))


def distortion(rect: Rectification, *, step: int = 4) -> tuple[Distortion, Distortion]:
    """(left, right) distortion figures of ``rect``."""
    return view_distortion(rect.left, rect.size, step), view_distortion(rect.right, rect.size, step)
