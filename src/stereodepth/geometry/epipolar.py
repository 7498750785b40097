"""Epipolar lines and epipoles of a fundamental matrix (convention x₂ᵀ F x₁ = 0).

The epipolar line of a left pixel x₁ in the right image is l₂ = F x₁, that of a right pixel x₂ in the left image is
l₁ = Fᵀ x₂. The epipoles are the null vectors: F e₁ = 0 (left) and Fᵀ e₂ = 0 (right). Lines are scaled so that
a² + b² = 1, which makes a·x + b·y + c the signed distance of (x, y) to the line in pixels.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import InvalidInputError
from .camera import as_finite_matrix, as_points2d
from .fundamental import homogeneous


def as_fundamental(F) -> np.ndarray:
    return as_finite_matrix(F, (3, 3), "F")


def epipolar_lines(F: npt.ArrayLike, points: npt.ArrayLike, image: int) -> np.ndarray:
    """Lines (N, 3) = (a, b, c) with a² + b² = 1 in the *other* image of the ``points`` of ``image`` (1 or 2)."""
    F = as_fundamental(F)
    if image not in (1, 2):
        raise InvalidInputError(f"image must be 1 (points in the left image) or 2 (right), got {image}")
    x = homogeneous(as_points2d(points))
    lines = x @ (F.T if image == 1 else F)
    norm = np.hypot(lines[:, 0], lines[:, 1])
    return lines / np.where(norm > 0, norm, 1.0)[:, None]


def epipoles(F: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Homogeneous epipoles (e₁, e₂), unit norm, with F e₁ = 0 and Fᵀ e₂ = 0 (the right singular vectors)."""
    F = as_fundamental(F)
    U, _, Vt = np.linalg.svd(F)
    e1, e2 = Vt[-1], U[:, -1]
    return _sign_fixed(e1), _sign_fixed(e2)


def _sign_fixed(e: np.ndarray) -> np.ndarray:
    k = 2 if abs(e[2]) > 1e-12 else int(np.argmax(np.abs(e)))
    return e * np.sign(e[k])


def epipolar_distances(F: npt.ArrayLike, pts1: npt.ArrayLike, pts2: npt.ArrayLike) -> np.ndarray:
    """Symmetric epipolar distance of each match in pixels: mean of the distance of x₂ to F x₁ and of x₁ to Fᵀ x₂."""
    p1, p2 = as_points2d(pts1, "pts1"), as_points2d(pts2, "pts2")
    l2 = epipolar_lines(F, p1, 1)
    l1 = epipolar_lines(F, p2, 2)
    d2 = np.abs(np.einsum("ij,ij->i", homogeneous(p2), l2))
    d1 = np.abs(np.einsum("ij,ij->i", homogeneous(p1), l1))
    return 0.5 * (d1 + d2)
