"""Fusion of per-view depth and normal maps into one point cloud (the consistency test of COLMAP's stereo fusion,
Schönberger, Zheng, Pollefeys & Frahm, ECCV 2016; Merrell et al., ICCV 2007).

Views are taken in turn as the reference. Every valid, not yet used pixel p of the reference gives the point X
(back-projected at its depth) and world normal n. In every other view j, X projects to pixel q (nearest) with
depth z_j(X); view j agrees when q is valid and unused and

    |z_j(q) - z_j(X)| <= depth_tolerance · z_j(X)             (relative depth)
    angle(n, n_j(q)) <= normal_tolerance                      (degrees, when both have normals)
    |π_ref(X_j(q)) - p| <= reprojection_tolerance             (pixels: q's own point seen back in the reference)

A point is kept when at least ``min_views`` views (the reference included) agree; its position, normal and colour
are the means over the agreeing pixels, which are then marked used so that no surface patch is emitted twice.

Fusion streams over the views: the maps may be mappings that load on demand (the workspace's), and each view's
world-frame normals and colour image are made when first needed and kept in an LRU cache under its budget, so
only the per-pixel "used" masks are held for the whole scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from .scene import Scene


@dataclass
class PointCloud:
    """Fused points (N, 3) float32 world, unit normals (N, 3) float32, colours (N, 3) uint8, and the number of
    views that agreed on each point (N,)."""
    points: np.ndarray
    normals: np.ndarray
    colors: np.ndarray
    support: np.ndarray

    def __len__(self) -> int:
        return len(self.points)


def _rgb8(image: np.ndarray) -> np.ndarray:
    img = image if image.ndim == 3 else np.repeat(image[..., None], 3, axis=2)
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        img = np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)
    return img


def fuse(scene: Scene, depths: dict[int, np.ndarray], normals: dict[int, np.ndarray] | None = None,
         min_views: int = 3, depth_tolerance: float = 0.01, normal_tolerance: float = 10.0,
         reprojection_tolerance: float = 2.0, colors: bool = True, cache=None) -> PointCloud:
    """Fuse ``depths`` (view index -> z-depth map, NaN = none) and optional ``normals`` (view index -> camera-frame
    normals (H, W, 3)) into a :class:`PointCloud`.

    Parameters:
        min_views: agreeing views a point needs, the reference included (default 3).
        depth_tolerance: relative depth difference (default 0.01).
        normal_tolerance: degrees (default 10).
        reprojection_tolerance: pixels (default 2).
        cache: the :class:`~stereodepth.mvs.cache.LRUCache` for world normals and images (default: a new one
            without a limit).
    """
    from .cache import LazyMaps, LRUCache

    if min_views < 1:
        raise InvalidInputError(f"min_views must be >= 1, got {min_views}")
    if not depths:
        raise InvalidInputError("fusion needs at least one depth map")
    for i, d in depths.items():
        w, h = scene.views[i].size
        if d.shape != (h, w):
            raise InvalidInputError(f"depth map of {scene.views[i].name} is {d.shape[1]}x{d.shape[0]}, its camera "
                                    f"is {w}x{h}")
    idx = sorted(depths)
    used = {i: ~np.isfinite(depths[i]) | ~(depths[i] > 0) for i in idx}
    cache = cache if cache is not None else LRUCache()
    # Rᵀ n per pixel, one view at a time
    world_normals = LazyMaps(cache, "world-normal", idx, lambda i: normals[i] @ scene.views[i].R)
    cos_tol = np.cos(np.radians(normal_tolerance))
    images = LazyMaps(cache, "rgb8", idx, lambda i: _rgb8(scene.views[i].image()))
    out_p, out_n, out_c, out_s = [], [], [], []
    for i in idx:
        ref = scene.views[i]
        ys, xs = np.nonzero(~used[i])
        if len(ys) == 0:
            continue
        z = depths[i][ys, xs].astype(np.float64)
        rays = np.stack([xs, ys, np.ones_like(xs)], axis=1).astype(np.float64) @ np.linalg.inv(ref.K).T
        X = (rays * z[:, None] - ref.t) @ ref.R
        n_ref = world_normals[i][ys, xs].astype(np.float64) if normals is not None else None
        sum_X, count = X.copy(), np.ones(len(ys), np.int64)
        sum_n = n_ref.copy() if n_ref is not None else None
        sum_c = images[i][ys, xs].astype(np.float64) if colors else None
        hits = []
        for j in idx:
            if j == i:
                continue
            V = scene.views[j]
            k, qx, qy, zj = V.nearest_pixels(X)
            dj = depths[j][qy, qx].astype(np.float64)
            good = ~used[j][qy, qx] & (np.abs(dj - zj[k]) <= depth_tolerance * zj[k])
            Xj = (np.stack([qx, qy, np.ones_like(qx)], axis=1) @ np.linalg.inv(V.K).T * dj[:, None] - V.t) @ V.R
            back, _ = ref.project(Xj)
            with np.errstate(invalid="ignore"):
                good &= np.hypot(back[:, 0] - xs[k], back[:, 1] - ys[k]) <= reprojection_tolerance
            if normals is not None:
                nj = world_normals[j][qy, qx].astype(np.float64)
                good &= (nj * n_ref[k]).sum(axis=1) >= cos_tol
            k, qx, qy = k[good], qx[good], qy[good]
            sum_X[k] += Xj[good]
            count[k] += 1
            if normals is not None:
                sum_n[k] += world_normals[j][qy, qx]
            if colors:
                sum_c[k] += images[j][qy, qx]
            hits.append((j, k, qx, qy))
        keep = count >= min_views
        used[i][ys[keep], xs[keep]] = True
        for j, k, qx, qy in hits:
            sel = keep[k]
            used[j][qy[sel], qx[sel]] = True
        if keep.any():
            out_p.append(sum_X[keep] / count[keep, None])
            if normals is not None:
                nn = sum_n[keep]
                out_n.append(nn / np.maximum(np.linalg.norm(nn, axis=1, keepdims=True), 1e-12))
            else:
                d = ref.center - out_p[-1]
                out_n.append(d / np.linalg.norm(d, axis=1, keepdims=True))
            out_c.append(sum_c[keep] / count[keep, None] if colors else np.full((keep.sum(), 3), 128.0))
            out_s.append(count[keep])
    if not out_p:
        e3 = np.zeros((0, 3), np.float32)
        return PointCloud(e3, e3.copy(), np.zeros((0, 3), np.uint8), np.zeros(0, np.int64))
    return PointCloud(np.concatenate(out_p).astype(np.float32), np.concatenate(out_n).astype(np.float32),
                      np.clip(np.concatenate(out_c) + 0.5, 0, 255).astype(np.uint8), np.concatenate(out_s))


def write_point_cloud(path, cloud: PointCloud):
    """Write ``cloud`` as binary PLY with normals and colours (io/ply.py, atomically)."""
    from ..io.ply import write_ply

    return write_ply(path, cloud.points, cloud.colors, normals=cloud.normals)
