"""Source-view selection for a reference view (Goesele, Snavely, Curless, Hoppe & Seitz, "Multi-view stereo for
community photo collections", ICCV 2007; as in COLMAP's PatchMatch, Schönberger et al., ECCV 2016).

Every candidate view V is scored over sample points f of the reference R that also fall inside V's image, each
with a weight c(f) that spreads R's image area over the samples:

    score(V) = Σ_f  c(f) · w_α(f) · w_s(f)
    w_α = min((α / α_max)², 1)                    α: triangulation angle at f between the two rays
    w_s = 2 / r if r >= 2,  1 if 1 <= r < 2,  r if r < 1     r = s_R / s_V, s = depth / focal (footprint)

The samples: R's image is cut into G × G cells (G = 24; the pixels nearest to each node of a G × G grid spanning
the image). The sparse points inside a cell share its weight, c = 1 / n_cell. A cell holding none, if its image has
texture (gray standard deviation >= 0.015 on [0, 1], PatchMatch's ``min_texture``: the dense stage cannot match a
flat cell anyway), is sampled by its node's ray back-projected at three depths of R's search range (near,
√(near·far), far), c = 1/3 each. So every cell with texture counts the same, wherever the sparse points are, and
a region without them still scores for the views that see it: COLMAP drops points triangulated under 1.5°, i.e.
the far background that only adjacent views share, and over its points alone fountain-P11's view 0 traded
neighbour 1 for view 5 (87 % of its depths within 1 % instead of 97 %). Without any sparse points every cell is
sampled at the three depths, c = 1 (the same ranking: one factor for all).

Views whose median angle is below ``min_angle`` (zero baseline) or that see none of the samples (no overlap) are
excluded. The score favours overlap (more of R's area shared), a useful baseline and a similar resolution.

The k sources are then picked greedily with diminishing returns per sample, so that together they cover the
reference rather than all see its middle: with S the views chosen so far and n_S(f) how many of them see f,

    gain(V | S) = Σ_f  c(f) · w_α(f) · w_s(f) · 2^(−n_S(f))

(the first pick is the best score; Goesele et al.'s global selection rewards coverage the same way). On
fountain-P11 the plain top-k left out the one neighbour that sees the far background of the last three views.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError, StereoDepthError
from .scene import Scene


def sample_points(scene: Scene, ref: int, grid: int = 24, min_texture: float = 0.015) -> tuple[np.ndarray, np.ndarray]:
    """The world points (N, 3) used to score views for ``ref`` and their weights c (N,): its sparse points inside
    its image, 1 / (the points in their cell); for each of the ``grid`` × ``grid`` cells without one whose image
    has texture (gray standard deviation >= ``min_texture`` on [0, 1]), its node's ray at 3 depths of the search
    range, 1/3 each. Without sparse points: every cell's 3 samples, weight 1."""
    view = scene.views[ref]
    w, h = view.size
    u, v = np.meshgrid(np.linspace(0, w - 1, grid), np.linspace(0, h - 1, grid))
    empty, weight = np.ones(grid * grid, bool), 1.0
    points, weights = np.zeros((0, 3)), np.zeros(0)
    if scene.points is not None and len(scene.points):
        uv, z = view.project(scene.points)
        inside = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
        if inside.any():
            cell = _cells(uv[inside], w, h, grid)
            count = np.bincount(cell, minlength=grid * grid)
            points, weights = scene.points[inside], 1.0 / count[cell]
            empty = (count == 0) & (_cell_texture(view, grid) >= min_texture)
            weight = 1 / 3
    if not empty.any():
        return points, weights
    near, far = scene.depth_range_of(ref)
    rays = np.stack([u.ravel()[empty], v.ravel()[empty], np.ones(empty.sum())], axis=1) @ np.linalg.inv(view.K).T
    grid_points = [(rays * depth - view.t) @ view.R for depth in (near, np.sqrt(near * far), far)]
    return np.concatenate([points, *grid_points]), np.concatenate([weights, np.full(3 * empty.sum(), weight)])


def _cells(uv: np.ndarray, w: int, h: int, grid: int) -> np.ndarray:
    """The cell (row-major index of the nearest of grid × grid nodes spanning the image) of each pixel (N, 2)."""
    node = np.rint(uv / [max(w - 1, 1), max(h - 1, 1)] * (grid - 1)).astype(np.int64)
    return node[:, 1] * grid + node[:, 0]


def _cell_texture(view, grid: int) -> np.ndarray:
    """The standard deviation of the view's gray image (on [0, 1]) over each cell, shape (grid²,)."""
    from .scene import gray_image

    gray = gray_image(view.image()).astype(np.float64)
    h, w = gray.shape
    v, u = np.mgrid[0:h, 0:w]
    cell = _cells(np.stack([u.ravel(), v.ravel()], axis=1), w, h, grid)
    n = np.maximum(np.bincount(cell, minlength=grid * grid), 1)
    mean = np.bincount(cell, gray.ravel(), grid * grid) / n
    return np.sqrt(np.maximum(np.bincount(cell, gray.ravel() ** 2, grid * grid) / n - mean ** 2, 0))


def score_views(scene: Scene, ref: int, min_angle: float = 1.0, max_angle: float = 10.0) -> np.ndarray:
    """The score of every view as a source for ``ref`` (0 for ``ref`` itself and excluded views)."""
    return point_scores(scene, ref, min_angle, max_angle)[0].sum(axis=1)


def point_scores(scene: Scene, ref: int, min_angle: float = 1.0,
                 max_angle: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """Per view and sample point: c · w_α · w_s (0 where the view does not see the point, and for ``ref`` and
    excluded views), shape (views, points); and whether the view sees the point (same shape, bool)."""
    X, weight = sample_points(scene, ref)
    R = scene.views[ref]
    _, z_r = R.project(X)
    ray_r = X - R.center
    ray_r /= np.linalg.norm(ray_r, axis=1, keepdims=True)
    scores = np.zeros((len(scene), len(X)))
    sees = np.zeros((len(scene), len(X)), bool)
    for i, V in enumerate(scene.views):
        if i == ref:
            continue
        uv, z = V.project(X)
        w, h = V.size
        inside = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
        if not inside.any():
            continue
        ray_v = X[inside] - V.center
        ray_v /= np.linalg.norm(ray_v, axis=1, keepdims=True)
        alpha = np.degrees(np.arccos(np.clip((ray_r[inside] * ray_v).sum(axis=1), -1, 1)))
        if np.median(alpha) < min_angle:
            continue
        r = (z_r[inside] / R.K[0, 0]) / (z[inside] / V.K[0, 0])
        w_s = np.where(r >= 2, 2 / r, np.where(r >= 1, 1.0, r))
        w_a = np.minimum((alpha / max_angle) ** 2, 1.0)
        scores[i, inside] = weight[inside] * w_a * w_s
        sees[i] = inside
    return scores, sees


def select_source_views(scene: Scene, ref: int, k: int = 5, min_angle: float = 1.0,
                        max_angle: float = 10.0) -> list[int]:
    """The indices of the (at most) ``k`` best source views for reference view ``ref``, best first.

    Parameters:
        k: how many source views (default 5).
        min_angle: degrees; views whose median triangulation angle is smaller are excluded (default 1).
        max_angle: degrees; the angle at which w_α saturates (default 10).

    Raises InvalidInputError when no view overlaps ``ref`` with a non-zero baseline.
    """
    if k < 1:
        raise InvalidInputError(f"the number of source views must be >= 1, got {k}")
    per_point, sees = point_scores(scene, ref, min_angle, max_angle)
    candidates = [int(i) for i in np.flatnonzero(per_point.sum(axis=1) > 0)]
    if not candidates:
        try:
            near, far = scene.depth_range_of(ref)
            where = f" (at depths {near:g}..{far:g} without sparse points: check depth_range)"
        except StereoDepthError:
            where = ""
        raise InvalidInputError(f"view {scene.views[ref].name} has no source view: no other view sees its scene "
                                f"points with a baseline (triangulation angle >= {min_angle} degrees){where}")
    chosen: list[int] = []
    seen_by = np.zeros(per_point.shape[1])
    while candidates and len(chosen) < k:
        gains = per_point[candidates] @ (0.5 ** seen_by)
        best = candidates.pop(int(np.argmax(gains)))  # the first of equal gains, in index order
        chosen.append(best)
        seen_by += sees[best]
    return chosen
