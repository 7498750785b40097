"""Triangulation of matched pixels: linear (DLT) and midpoint; disparity to 3-D through a rectified pair.

DLT (Hartley & Zisserman 2003, §12.2): each view gives x·p₃ᵀX − p₁ᵀX = 0 and y·p₃ᵀX − p₂ᵀX = 0; X is the right
singular vector of the smallest singular value of the 4x4 system (rows scaled to unit norm for conditioning).
Midpoint (Beardsley, Zisserman & Murray 1994): the point halfway between the closest points of the two back-
projected rays c₁ + s·r₁ and c₂ + u·r₂.

For a rectified pair with P₁ = K₀[I | 0], P₂ = K₁[I | −B e_x] (same f and cy, principal points cx₀, cx₁), a left
pixel (x, y) with disparity d matches (x − d, y) and triangulates to

    Z = f·B / (d + doffs),  doffs = cx₁ − cx₀,  X = (x − cx₀)·Z / f,  Y = (y − cy)·Z / f

the Middlebury relation that depth.py uses.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..depth import disparity_to_point_map
from ..errors import InvalidInputError
from .camera import as_finite_matrix, as_points2d


def as_projection(P, name: str) -> np.ndarray:
    return as_finite_matrix(P, (3, 4), f"{name} (a projection matrix)")


def triangulate_dlt(P1: npt.ArrayLike, P2: npt.ArrayLike, pts1: npt.ArrayLike, pts2: npt.ArrayLike) -> np.ndarray:
    """3-D points (N, 3) from matches pts1 <-> pts2 (N x 2 pixels) seen by projections P1, P2 (3x4), by DLT.

    Points at infinity (homogeneous w = 0) come back as NaN.
    """
    P1, P2 = as_projection(P1, "P1"), as_projection(P2, "P2")
    p1, p2 = as_points2d(pts1, "pts1"), as_points2d(pts2, "pts2")
    if len(p1) != len(p2):
        raise InvalidInputError(f"pts1 has {len(p1)} points and pts2 {len(p2)}; give one match per row")
    A = np.empty((len(p1), 4, 4))
    A[:, 0] = p1[:, :1] * P1[2] - P1[0]
    A[:, 1] = p1[:, 1:] * P1[2] - P1[1]
    A[:, 2] = p2[:, :1] * P2[2] - P2[0]
    A[:, 3] = p2[:, 1:] * P2[2] - P2[1]
    A /= np.linalg.norm(A, axis=2, keepdims=True)
    _, _, Vt = np.linalg.svd(A)
    Xh = Vt[:, -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        X = Xh[:, :3] / Xh[:, 3:]
    X[np.abs(Xh[:, 3]) < 1e-15] = np.nan
    return X


def camera_center(P) -> np.ndarray:
    """The centre c of a finite camera P = M[I | −c]: c = −M⁻¹ p₄."""
    P = as_projection(P, "P")
    return -np.linalg.solve(P[:, :3], P[:, 3])


def triangulate_midpoint(P1: npt.ArrayLike, P2: npt.ArrayLike, pts1: npt.ArrayLike, pts2: npt.ArrayLike) -> np.ndarray:
    """3-D points (N, 3): the midpoints of the shortest segments between the two back-projected rays.

    Parallel rays (no unique closest points) give NaN.
    """
    P1, P2 = as_projection(P1, "P1"), as_projection(P2, "P2")
    p1, p2 = as_points2d(pts1, "pts1"), as_points2d(pts2, "pts2")
    if len(p1) != len(p2):
        raise InvalidInputError(f"pts1 has {len(p1)} points and pts2 {len(p2)}; give one match per row")
    c1, c2 = camera_center(P1), camera_center(P2)
    r1 = np.column_stack([p1, np.ones(len(p1))]) @ np.linalg.inv(P1[:, :3]).T
    r2 = np.column_stack([p2, np.ones(len(p2))]) @ np.linalg.inv(P2[:, :3]).T
    b = c2 - c1
    # minimise |c1 + s r1 - c2 - u r2|²: [r1·r1, -r1·r2; r1·r2, -r2·r2] [s, u] = [r1·b, r2·b]
    a11 = (r1 * r1).sum(1)
    a12 = (r1 * r2).sum(1)
    a22 = (r2 * r2).sum(1)
    b1 = r1 @ b
    b2 = r2 @ b
    det = a11 * a22 - a12 * a12
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (b1 * a22 - a12 * b2) / det
        u = (a12 * b1 - a11 * b2) / det
    X = 0.5 * ((c1 + s[:, None] * r1) + (c2 + u[:, None] * r2))
    X[np.abs(det) <= 1e-12 * a11 * a22] = np.nan
    return X


def rectified_projections(focal: float, cx0: float, cx1: float, cy: float, baseline: float) -> tuple[np.ndarray, np.ndarray]:
    """P₁ = K₀[I | 0] and P₂ = K₁[I | −B e_x] of a rectified pair (square pixels, shared f and cy)."""
    K0 = np.array([[focal, 0, cx0], [0, focal, cy], [0, 0, 1.0]])
    K1 = np.array([[focal, 0, cx1], [0, focal, cy], [0, 0, 1.0]])
    P1 = np.hstack([K0, np.zeros((3, 1))])
    P2 = K1 @ np.hstack([np.eye(3), np.array([[-baseline], [0.0], [0.0]])])
    return P1, P2


def disparity_to_points_rectified(disparity: np.ndarray, focal: float, cx0: float, cy: float, baseline: float,
                                  doffs: float = 0.0) -> np.ndarray:
    """(H, W, 3) float32 points in the left rectified camera frame from a disparity map (NaN = invalid).

    Z = f·B / (d + doffs); X = (x − cx₀)·Z / f; Y = (y − cy)·Z / f. Pixels with NaN disparity or d + doffs ≤ 0
    give NaN points. Units are those of the baseline. The computation is :func:`stereodepth.depth.disparity_to_point_map`.
    """
    return disparity_to_point_map(np.asarray(disparity), focal, cx0, cy, baseline, doffs)
