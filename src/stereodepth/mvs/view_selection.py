"""Source-view selection for a reference view (Goesele, Snavely, Curless, Hoppe & Seitz, "Multi-view stereo for
community photo collections", ICCV 2007; as in COLMAP's PatchMatch, Schönberger et al., ECCV 2016).

Every candidate view V is scored over the sample points f the reference R sees (the sparse points inside R's
image, or, without them, a grid of R's pixels back-projected at three depths of the search range) that also fall
inside V's image:

    score(V) = Σ_f  w_α(f) · w_s(f)
    w_α = min((α / α_max)², 1)                    α: triangulation angle at f between the two rays
    w_s = 2 / r if r >= 2,  1 if 1 <= r < 2,  r if r < 1     r = s_R / s_V, s = depth / focal (footprint)

Views whose median angle is below ``min_angle`` (zero baseline) or that see none of the points (no overlap) are
excluded. The score favours overlap (more shared points), a useful baseline and a similar resolution.

The k sources are then picked greedily with diminishing returns per point, so that together they cover the
reference rather than all see its middle: with S the views chosen so far and n_S(f) how many of them see f,

    gain(V | S) = Σ_f  w_α(f) · w_s(f) · 2^(−n_S(f))

(the first pick is the best score; Goesele et al.'s global selection rewards coverage the same way). On
fountain-P11 the plain top-k left out the one neighbour that sees the far background of the last three views.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError, StereoDepthError
from .scene import Scene


def sample_points(scene: Scene, ref: int, grid: int = 24) -> np.ndarray:
    """The world points used to score views for ``ref``: its visible sparse points, else a grid at 3 depths."""
    view = scene.views[ref]
    w, h = view.size
    if scene.points is not None and len(scene.points):
        uv, z = view.project(scene.points)
        inside = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
        if inside.sum() >= 10:
            return scene.points[inside]
    near, far = scene.depth_range_of(ref)
    u, v = np.meshgrid(np.linspace(0, w - 1, grid), np.linspace(0, h - 1, grid))
    out = []
    for depth in (near, np.sqrt(near * far), far):
        rays = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=1) @ np.linalg.inv(view.K).T
        out.append((rays * depth - view.t) @ view.R)
    return np.concatenate(out)


def score_views(scene: Scene, ref: int, min_angle: float = 1.0, max_angle: float = 10.0) -> np.ndarray:
    """The score of every view as a source for ``ref`` (0 for ``ref`` itself and excluded views)."""
    return point_scores(scene, ref, min_angle, max_angle)[0].sum(axis=1)


def point_scores(scene: Scene, ref: int, min_angle: float = 1.0,
                 max_angle: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """Per view and sample point: w_α · w_s (0 where the view does not see the point, and for ``ref`` and
    excluded views), shape (views, points); and whether the view sees the point (same shape, bool)."""
    X = sample_points(scene, ref)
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
        scores[i, inside] = w_a * w_s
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
