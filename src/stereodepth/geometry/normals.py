"""Normal maps: from a depth map, their angular error, encoding as an 8-bit picture, and the gradient field a normal
map implies.

:func:`normals_from_depth`: the cross product of the back-projected neighbours (central differences), in the camera
frame, oriented towards the camera; NaN where a neighbour is missing. Multi-view stereo gives its depth maps normals
with it; photometric stereo and normal integration use the rest."""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError


def check_normals(normals, name: str = "normals") -> np.ndarray:
    """Return ``normals`` as float64 (H, W, 3); NaN marks pixels without a normal."""
    n = np.asarray(normals, dtype=np.float64)
    if n.ndim != 3 or n.shape[2] != 3:
        raise InvalidInputError(f"{name} must be an (H, W, 3) array, got shape {n.shape}")
    return n


def angular_error(normals, reference, mask=None) -> np.ndarray:
    """Per-pixel angle in degrees between two unit-normal maps, ``acos(clip(n . r, -1, 1))``; NaN where either
    is NaN or outside ``mask``."""
    n, r = check_normals(normals), check_normals(reference, "reference")
    if n.shape != r.shape:
        raise InvalidInputError(f"normal maps differ in shape: {n.shape} vs {r.shape}")
    dot = np.clip((n * r).sum(axis=2), -1.0, 1.0)
    err = np.degrees(np.arccos(dot))
    if mask is not None:
        err = np.where(np.asarray(mask, dtype=bool), err, np.nan)
    return err


def mean_angular_error(normals, reference, mask=None) -> float:
    """Mean of :func:`angular_error` over the pixels where both maps are defined (and ``mask`` is True)."""
    err = angular_error(normals, reference, mask)
    if not np.isfinite(err).any():
        raise InvalidInputError("no pixel has both normals defined")
    return float(np.nanmean(err))


def normals_to_rgb(normals) -> np.ndarray:
    """uint8 picture of a normal map in the usual colouring, from the viewer's side: red = x (right), green = up,
    blue = towards the viewer, each mapped from [-1, 1] to [0, 255]; NaN pixels are black."""
    n = check_normals(normals)
    view = np.stack([n[..., 0], -n[..., 1], -n[..., 2]], axis=2)
    rgb = np.clip(np.round((view + 1.0) * 127.5), 0, 255)
    rgb[~np.isfinite(view).all(axis=2)] = 0
    return rgb.astype(np.uint8)


def to_gradients(normals, K=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The linear constraints a normal map puts on depth: ``a_u * dz/du + b_u = 0`` and ``a_v * dz/dv + b_v = 0``.

    Orthographic (``K=None``; ``z`` is depth in pixel units): ``z_u = -n_x / n_z``, so ``a_u = a_v = n_z``,
    ``b_u = n_x``, ``b_v = n_y``. Perspective (``K`` given; the unknown is ``log z``, Durou et al.):
    with the ray ``r = ((u - c_x)/f_x, (v - c_y)/f_y, 1)``, ``(log z)_u = -n_x / (f_x n . r)``, so
    ``a_u = f_x n . r``, ``a_v = f_y n . r``, ``b_u = n_x``, ``b_v = n_y``. Camera frame, ``u`` = column, ``v`` = row.

    Returns ``(a_u, b_u, a_v, b_v)``, each (H, W) float64. The multiplied form (instead of ``-n_x / n_z``) stays
    bounded at grazing normals.
    """
    n = check_normals(normals)
    nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
    if K is None:
        return nz, nx, nz, ny
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InvalidInputError(f"K must be a 3x3 intrinsic matrix with positive focal lengths, got {K.tolist()}")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    H, W = nx.shape
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    ndotr = nx * (u - cx) / fx + ny * (v - cy) / fy + nz
    return fx * ndotr, nx, fy * ndotr, ny


def normals_from_depth(K: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 unit normals of the surface ``depth`` (z-depth, NaN = none) seen through ``K``."""
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    X = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(K).T * depth[..., None]
    dx = np.full_like(X, np.nan)
    dy = np.full_like(X, np.nan)
    dx[:, 1:-1] = X[:, 2:] - X[:, :-2]
    dy[1:-1] = X[2:] - X[:-2]
    n = np.cross(dx, dy)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    flip = (n * X).sum(axis=-1) > 0
    n[flip] *= -1
    return n.astype(np.float32)
