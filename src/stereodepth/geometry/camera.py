"""Pinhole camera with Brown-Conrady lens distortion: projection, unprojection and undistortion maps.

A point X in the camera frame projects to normalised coordinates ``x = X/Z, y = Y/Z``; the lens moves them to

    r² = x² + y²
    radial = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)
    x_d = x·radial + 2 p1 x y + p2 (r² + 2x²)
    y_d = y·radial + p1 (r² + 2y²) + 2 p2 x y

and the intrinsic matrix K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] gives the pixel ``K (x_d, y_d, 1)ᵀ``
(Brown 1966; Conrady 1919; the coefficient order ``(k1, k2, p1, p2[, k3[, k4, k5, k6]])`` is OpenCV's).
Unprojection inverts the lens by fixed-point iteration, as OpenCV's ``undistortPoints`` does.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..errors import InvalidInputError


def as_distortion(dist) -> np.ndarray:
    """Return the distortion coefficients as a float64 vector of 8 (k1, k2, p1, p2, k3, k4, k5, k6), zero-padded."""
    d = np.zeros(8) if dist is None else np.asarray(dist, dtype=np.float64).ravel()
    if d.size not in (0, 4, 5, 8):
        raise InvalidInputError(
            f"distortion must have 4, 5 or 8 coefficients (k1, k2, p1, p2[, k3[, k4, k5, k6]]), got {d.size}")
    if not np.isfinite(d).all():
        raise InvalidInputError("distortion coefficients contain NaN or infinite values")
    out = np.zeros(8)
    out[:d.size] = d
    return out


def as_finite_matrix(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``value`` as a float64 array of ``shape`` with finite entries; InvalidInputError names which of the two
    it is not (a wrong shape, or NaN / infinity at an entry)."""
    a = np.asarray(value, dtype=np.float64)
    text = "x".join(map(str, shape))
    if a.shape != shape:
        raise InvalidInputError(f"{name} must be a {text} matrix, got shape {a.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if len(bad):
        raise InvalidInputError(f"{name} holds {a[tuple(bad[0])]} at {list(map(int, bad[0]))} (and {len(bad) - 1} "
                                f"more NaN or infinite entries); give a finite {text} matrix")
    return a


def as_intrinsics(K) -> np.ndarray:
    """Check a 3x3 intrinsic matrix (finite, positive focal lengths, last row 0 0 1) and return it as float64."""
    K = as_finite_matrix(K, (3, 3), "K")
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0:
        raise InvalidInputError(f"K must be upper triangular with positive focal lengths and last row [0 0 1]; got {K.tolist()}")
    return K


def as_points2d(points, name: str = "points") -> np.ndarray:
    """Return an (N, 2) float64 array of image points (accepts OpenCV's (N, 1, 2))."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 3 and p.shape[1] == 1:
        p = p[:, 0]
    if p.ndim != 2 or p.shape[1] != 2:
        raise InvalidInputError(f"{name} must be an (N, 2) array of x, y pixel coordinates, got shape {p.shape}")
    if not np.isfinite(p).all():
        raise InvalidInputError(f"{name} contains NaN or infinite coordinates")
    return p


def distort_normalized(xy: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Apply the lens model to normalised coordinates (..., 2); ``dist`` as from :func:`as_distortion`."""
    k1, k2, p1, p2, k3, k4, k5, k6 = dist
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd, yd], axis=-1)


def undistort_normalized(xyd: np.ndarray, dist: np.ndarray, iterations: int = 40) -> np.ndarray:
    """Invert :func:`distort_normalized` by fixed-point iteration x ← (x_d − tangential(x)) / radial(x)."""
    if not dist.any():
        return xyd.copy()
    k1, k2, p1, p2, k3, k4, k5, k6 = dist
    xd, yd = xyd[..., 0], xyd[..., 1]
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):
        r2 = x * x + y * y
        icdist = (1 + r2 * (k4 + r2 * (k5 + r2 * k6))) / (1 + r2 * (k1 + r2 * (k2 + r2 * k3)))
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x = (xd - dx) * icdist
        y = (yd - dy) * icdist
    return np.stack([x, y], axis=-1)


def pixels_to_normalized(points: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixel coordinates (..., 2) -> normalised coordinates through K⁻¹ (skew included)."""
    y = (points[..., 1] - K[1, 2]) / K[1, 1]
    x = (points[..., 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    return np.stack([x, y], axis=-1)


def normalized_to_pixels(xy: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Normalised coordinates (..., 2) -> pixel coordinates through K."""
    u = K[0, 0] * xy[..., 0] + K[0, 1] * xy[..., 1] + K[0, 2]
    v = K[1, 1] * xy[..., 1] + K[1, 2]
    return np.stack([u, v], axis=-1)


@dataclass(frozen=True)
class Camera:
    """A calibrated camera: intrinsics ``K`` (3x3), distortion ``dist`` (8 coefficients) and image ``size`` (w, h)."""

    K: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(8))
    size: tuple[int, int] | None = None

    def __post_init__(self):
        object.__setattr__(self, "K", as_intrinsics(self.K))
        object.__setattr__(self, "dist", as_distortion(self.dist))
        if self.size is not None:
            try:
                w, h = (int(v) for v in self.size)
            except (TypeError, ValueError, OverflowError):
                raise InvalidInputError(f"camera size must be two positive integers (width, height), got "
                                        f"{self.size}") from None
            if w <= 0 or h <= 0:
                raise InvalidInputError(f"camera size must be positive (width, height), got {self.size}")
            object.__setattr__(self, "size", (w, h))

    def project(self, points3d, R=None, t=None) -> np.ndarray:
        """Project world points (N, 3) to distorted pixels (N, 2): X_cam = R X + t, then the lens, then K."""
        X = np.asarray(points3d, dtype=np.float64).reshape(-1, 3)
        if R is not None:
            X = X @ np.asarray(R, dtype=np.float64).T
        if t is not None:
            X = X + np.asarray(t, dtype=np.float64).ravel()
        if (X[:, 2] <= 0).any():
            raise InvalidInputError("some points lie behind the camera (Z <= 0); they have no projection")
        xy = X[:, :2] / X[:, 2:3]
        return normalized_to_pixels(distort_normalized(xy, self.dist), self.K)

    def unproject(self, pixels) -> np.ndarray:
        """Distorted pixels (N, 2) -> undistorted normalised coordinates (N, 2); the ray is (x, y, 1)."""
        p = as_points2d(pixels, "pixels")
        return undistort_normalized(pixels_to_normalized(p, self.K), self.dist)

    def undistort_pixels(self, pixels, K_new=None) -> np.ndarray:
        """Distorted pixels -> the pixels an ideal (distortion-free) camera with ``K_new`` (default K) would see."""
        return normalized_to_pixels(self.unproject(pixels), self.K if K_new is None else as_intrinsics(K_new))


def homography_map(camera: Camera, H: npt.ArrayLike, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Maps (map_x, map_y) of shape (h, w) float32 for ``cv2.remap`` that warp the image of ``camera`` by the
    homography ``H`` applied to its *undistorted* pixels: output q samples the source at ``K dist(K⁻¹ H⁻¹ q)``.
    Output pixels whose ray points behind the camera get the coordinate -1e6 (outside every image)."""
    w, h = size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    M = np.linalg.inv(camera.K) @ np.linalg.inv(np.asarray(H, dtype=np.float64))
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ M.T
    z = rays[..., 2]
    behind = z <= 1e-12
    z = np.where(behind, 1.0, z)
    xy = rays[..., :2] / z[..., None]
    src = normalized_to_pixels(distort_normalized(xy, camera.dist), camera.K)
    src[behind] = -1e6
    src[~np.isfinite(src)] = -1e6
    return src[..., 0].astype(np.float32), src[..., 1].astype(np.float32)


def undistort_rectify_map(camera: Camera, R: npt.ArrayLike, K_new: npt.ArrayLike, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Maps for ``cv2.remap`` of a rotated ideal camera ``K_new`` looking through the real lens: output q samples
    the source at ``K dist(π(Rᵀ K_new⁻¹ q))`` (what OpenCV's ``initUndistortRectifyMap`` computes); ``R`` turns
    the camera's frame into the new one."""
    H = np.asarray(K_new, dtype=np.float64) @ np.asarray(R, dtype=np.float64) @ np.linalg.inv(camera.K)
    return homography_map(camera, H, size)
