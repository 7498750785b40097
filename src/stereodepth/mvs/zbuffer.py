"""Depth maps of a point set by z-buffering, and the voxel method's per-view maps and oriented cloud.

A point X splats into view v as a square of half size ``round(f r / z)`` pixels (r its radius, z its depth, at
least one pixel) and the nearest point wins each pixel. A voxel centre X is *seen* by v when it is within one voxel
of the z-buffered surface at its pixel, ``z_v(X) - D_v(q) <= voxel size``; its cloud normal is the surface normal of
the z-buffered depth map of the view that sees it most frontally (largest cosine between the normal and the
direction to the camera), so it faces a camera that sees it. This is right for ring captures (temple, dino), where
the mean camera centre lies inside the object.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError
from .scene import Scene


def zbuffer_depth(view, points: np.ndarray, radius: float) -> np.ndarray:
    """The z-depth map of ``points`` (N, 3) seen by ``view``, each splatted as a square of its projected size
    ``f radius / z`` (at least one pixel), nearest point wins; NaN where none lands."""
    w, h = view.size
    depth = np.full((h, w), np.inf)
    uv, z = view.project(points)
    ok = z > 0
    uv, z = uv[ok], z[ok]
    half = np.maximum(np.ceil(view.K[0, 0] * radius / z - 0.5), 0).astype(int)
    for r in np.unique(half):
        sel = half == r
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                x = np.round(uv[sel, 0]).astype(int) + dx
                y = np.round(uv[sel, 1]).astype(int) + dy
                m = (x >= 0) & (x < w) & (y >= 0) & (y < h)
                np.minimum.at(depth, (y[m], x[m]), z[sel][m])
    depth[~np.isfinite(depth)] = np.nan
    return depth.astype(np.float32)


def oriented_normals(scene: Scene, points: np.ndarray, depths, normals, tolerance: float) -> np.ndarray:
    """Unit normals (N, 3) for ``points``: from the view that sees each point most frontally (see the module
    docstring); a point no view sees faces its nearest camera."""
    best = np.full(len(points), -np.inf)
    out = np.zeros((len(points), 3))
    for i, v in enumerate(scene.views):
        k, xi, yi, z = v.nearest_pixels(points)
        d = depths[i][yi, xi].astype(np.float64)
        with np.errstate(invalid="ignore"):
            seen = np.abs(z[k] - d) <= tolerance
        n = normals[i][yi, xi].astype(np.float64) @ v.R  # world frame
        to_cam = v.center - points[k]
        to_cam /= np.maximum(np.linalg.norm(to_cam, axis=1, keepdims=True), 1e-12)
        n = np.where(np.isfinite(n).all(axis=1, keepdims=True), n, to_cam)
        score = np.where(seen, (n * to_cam).sum(axis=1), -np.inf)
        better = score > best[k]
        best[k[better]] = score[better]
        out[k[better]] = n[better]
    unseen = ~np.isfinite(best)
    if unseen.any():
        centres = np.array([v.center for v in scene.views])
        nearest = np.argmin(np.linalg.norm(points[unseen, None] - centres[None], axis=2), axis=1)
        out[unseen] = centres[nearest] - points[unseen]
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


def voxel_maps(scene: Scene, progress=None):
    """Voxel colouring (or space carving when the cameras surround the box) from mvs/voxel_colouring.py; depth
    maps by z-buffering the coloured voxels, normals from them, the voxels as the cloud with normals that face
    the camera that sees them. Returns (depths, normals, cloud), the maps as view index -> array."""
    from . import voxel_colouring as vc
    from .fusion import PointCloud
    from ..geometry.normals import normals_from_depth

    bounds = vc.scene_bounds(scene)
    try:
        model = vc.voxel_colouring(scene, bounds)
    except InvalidInputError:
        model = vc.space_carving(scene, bounds)
    pts, cols = model.points()
    depths, normals = {}, {}
    for i, v in enumerate(scene.views):
        depths[i] = zbuffer_depth(v, pts, 0.5 * model.size)
        normals[i] = normals_from_depth(v.K, depths[i])
        if progress:
            progress("voxels", i)
    n = oriented_normals(scene, pts, depths, normals, model.size)
    cloud = PointCloud(pts.astype(np.float32), n.astype(np.float32), cols, np.ones(len(pts), np.int64))
    return depths, normals, cloud
