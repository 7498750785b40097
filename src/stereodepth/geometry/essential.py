"""The essential matrix: E = [t]× R, F = K₂⁻ᵀ E K₁⁻¹, and its decomposition into R, t with the cheirality check.

Pose convention: a point X₁ in the left camera frame is X₂ = R X₁ + t in the right one (OpenCV's stereo R, T).
The decomposition follows Hartley & Zisserman (2003, §9.6): with E = U diag(1, 1, 0) Vᵀ and
W = [[0, −1, 0], [1, 0, 0], [0, 0, 1]], R ∈ {U W Vᵀ, U Wᵀ Vᵀ}, t = ±u₃; the one pose that puts the triangulated
points in front of both cameras wins (Longuet-Higgins 1981).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .camera import as_finite_matrix, as_intrinsics
from .fundamental import canonical, check_matches


def skew(v) -> np.ndarray:
    """[v]×, the matrix of the cross product: [v]× w = v × w."""
    x, y, z = np.asarray(v, dtype=np.float64).ravel()
    return np.array([[0, -z, y], [z, 0, -x], [-y, x, 0.0]])


def essential_from_pose(R: npt.ArrayLike, t: npt.ArrayLike) -> np.ndarray:
    """E = [t]× R."""
    return skew(t) @ np.asarray(R, dtype=np.float64)


def fundamental_from_essential(E: npt.ArrayLike, K1: npt.ArrayLike, K2: npt.ArrayLike) -> np.ndarray:
    """F = K₂⁻ᵀ E K₁⁻¹, canonically scaled (unit norm, largest entry positive)."""
    K1, K2 = as_intrinsics(K1), as_intrinsics(K2)
    return canonical(np.linalg.inv(K2).T @ np.asarray(E, dtype=np.float64) @ np.linalg.inv(K1))


def fundamental_from_pose(K1: npt.ArrayLike, K2: npt.ArrayLike, R: npt.ArrayLike, t: npt.ArrayLike) -> np.ndarray:
    """F of a calibrated pair, from intrinsics and the pose (R, t) of the right camera relative to the left."""
    return fundamental_from_essential(essential_from_pose(R, t), K1, K2)


def essential_from_fundamental(F: npt.ArrayLike, K1: npt.ArrayLike, K2: npt.ArrayLike) -> np.ndarray:
    """E = K₂ᵀ F K₁, projected onto the essential manifold (singular values 1, 1, 0)."""
    K1, K2 = as_intrinsics(K1), as_intrinsics(K2)
    E = K2.T @ np.asarray(F, dtype=np.float64) @ K1
    U, _, Vt = np.linalg.svd(E)
    return U @ np.diag([1.0, 1.0, 0.0]) @ Vt


def decompose_essential(E: npt.ArrayLike) -> list[tuple[np.ndarray, np.ndarray]]:
    """The four (R, t) candidates of E, with det R = +1 and |t| = 1."""
    E = as_finite_matrix(E, (3, 3), "E")
    U, _, Vt = np.linalg.svd(E)
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    W = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    t = U[:, 2]
    return [(U @ W @ Vt, t), (U @ W @ Vt, -t), (U @ W.T @ Vt, t), (U @ W.T @ Vt, -t)]


def recover_pose(E: npt.ArrayLike, pts1: npt.ArrayLike, pts2: npt.ArrayLike, K1: npt.ArrayLike,
                K2: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (R, t) of E that satisfies cheirality, and the mask of matches in front of both cameras.

    Each candidate triangulates every match (DLT on normalised coordinates) and counts the points with positive
    depth in both views; the candidate with most such points is returned (t has unit norm: scale is unknown).
    """
    from .triangulate import triangulate_dlt  # local import: triangulate imports nothing from here

    p1, p2 = check_matches(pts1, pts2, 1)
    K1, K2 = as_intrinsics(K1), as_intrinsics(K2)
    P1 = K1 @ np.hstack([np.eye(3), np.zeros((3, 1))])
    best = None
    for R, t in decompose_essential(E):
        P2 = K2 @ np.hstack([R, t[:, None]])
        X = triangulate_dlt(P1, P2, p1, p2)
        z1 = X[:, 2]
        z2 = X @ R[2] + t[2]
        front = (z1 > 0) & (z2 > 0)
        if best is None or front.sum() > best[2].sum():
            best = (R, t, front)
    return best
