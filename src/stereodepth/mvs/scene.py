"""The multi-view scene model: a :class:`View` is one image with its calibrated camera, a :class:`Scene` a set of
views in one world frame, with optional sparse points and a depth range.

Conventions (the package's): a world point X projects to ``x ~ K [R | t] X``, ``R, t`` world-to-camera; the camera
centre is ``C = -Rᵀ t``; depth is z-depth along the optical axis, ``z = (R X + t)_3``, in the scene's unit.

Scaling by ``s`` resizes images and intrinsics together with the pixel-centre convention (pixel i covers
[i - 0.5, i + 0.5]): ``f' = f s`` and ``c' = (c + 0.5) s - 0.5``, which is what ``cv2.resize`` does to the samples.

Example::

    from stereodepth.mvs import read_scene
    scene = read_scene("../shared/data/mvs/strecha_fountain_P11").scaled(0.5)
    view = scene.views[0]; image = view.image(); near, far = scene.depth_range_of(0)
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InvalidInputError
from ..geometry.camera import Camera, as_finite_matrix


def _rotation(R, name: str) -> np.ndarray:
    R = as_finite_matrix(R, (3, 3), f"{name}: R")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
        raise InvalidInputError(f"{name}: R is not a rotation (RRᵀ != I or det < 0): {np.round(R, 6).tolist()}")
    return R


@dataclass(frozen=True, eq=False)
class View:
    """One image of a scene and its camera.

    Attributes:
        name: the image file name as the scene lists it (``0000.jpg``); ``stem`` drops the extension.
        camera: intrinsics ``K``, distortion and ``size`` (width, height) at this view's resolution.
        R, t: world-to-camera rotation (3x3) and translation (3,).
        path: the image file, or None when ``pixels`` holds the image.
        pixels: the image array (H, W) or (H, W, 3), or None to read ``path`` on demand.
        scale: the factor from the file's resolution to ``camera.size`` (1.0 unless :meth:`scaled`).
        lens: a fisheye lens (:class:`stereodepth.mvs.lens.FisheyeLens`) that ``camera.dist`` cannot hold, or
            None. A view with a lens or a non-zero ``dist`` must go through :func:`stereodepth.mvs.undistort.
            undistort_scene` before dense matching: projection here is the ideal pinhole.
    """

    name: str
    camera: Camera
    R: np.ndarray
    t: np.ndarray
    path: Path | None = None
    pixels: np.ndarray | None = field(default=None, repr=False)
    scale: float = 1.0
    lens: object | None = None

    def __post_init__(self):
        object.__setattr__(self, "R", _rotation(self.R, self.name))
        t = np.asarray(self.t, dtype=np.float64).ravel()
        if t.shape != (3,) or not np.isfinite(t).all():
            raise InvalidInputError(f"{self.name}: t must be 3 finite values, got {t.tolist()}")
        object.__setattr__(self, "t", t)
        if self.camera.size is None:
            raise InvalidInputError(f"{self.name}: the camera needs an image size (width, height)")
        if self.path is not None:
            object.__setattr__(self, "path", Path(self.path))
        if self.pixels is None and self.path is None:
            raise InvalidInputError(f"{self.name}: a view needs an image array or an image path")

    @property
    def stem(self) -> str:
        return Path(self.name).stem

    @property
    def K(self) -> np.ndarray:
        return self.camera.K

    @property
    def size(self) -> tuple[int, int]:
        return self.camera.size  # type: ignore[return-value]

    @property
    def center(self) -> np.ndarray:
        """The camera centre in world coordinates, C = -Rᵀ t."""
        return -self.R.T @ self.t

    @property
    def P(self) -> np.ndarray:
        """The 3x4 projection matrix K [R | t]."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def axis(self) -> np.ndarray:
        """The optical axis (viewing direction) in world coordinates, the third row of R."""
        return self.R[2].copy()

    def to_camera(self, X) -> np.ndarray:
        """World points (N, 3) -> camera-frame points (N, 3)."""
        return np.asarray(X, dtype=np.float64).reshape(-1, 3) @ self.R.T + self.t

    def project(self, X) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 3) -> (pixels (N, 2), depths (N,)) with the ideal pinhole (distortion ignored);
        points with depth <= 0 get NaN pixels."""
        Xc = self.to_camera(X)
        z = Xc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (Xc @ self.K.T)[:, :2] / z[:, None]
        uv[z <= 0] = np.nan
        return uv, z

    def nearest_pixels(self, X) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The world points (N, 3) that project inside the image, each at its nearest pixel: (their indices k,
        int64 columns, int64 rows, and the depths (N,) of every point), by :meth:`project`."""
        uv, z = self.project(X)
        w, h = self.size
        with np.errstate(invalid="ignore"):
            x, y = np.round(uv[:, 0]), np.round(uv[:, 1])
            inside = (z > 0) & (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
        k = np.nonzero(inside)[0]
        return k, x[k].astype(np.int64), y[k].astype(np.int64), z

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """A z-depth map (H, W) -> world points (H, W, 3) (NaN where depth is NaN)."""
        h, w = depth.shape
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(self.K).T
        Xc = rays * depth[..., None]
        return (Xc - self.t) @ self.R

    def image(self) -> np.ndarray:
        """The image at this view's resolution (read from ``path`` and resized by ``scale`` when needed)."""
        if self.pixels is not None:
            return self.pixels
        from ..io.images import read_image

        image = read_image(self.path)
        w, h = self.size
        if (image.shape[1], image.shape[0]) != (w, h):
            import cv2

            full = (round(image.shape[1] * self.scale), round(image.shape[0] * self.scale))
            if full != (w, h):
                raise InvalidInputError(f"image {self.path} is {image.shape[1]}x{image.shape[0]} but its camera "
                                        f"says {round(w / self.scale)}x{round(h / self.scale)}")
            interp = cv2.INTER_AREA if self.scale < 1 else cv2.INTER_LINEAR
            image = cv2.resize(image, (w, h), interpolation=interp)
        return image

    def scaled(self, s: float) -> "View":
        """This view at ``s`` times its resolution: K scaled about pixel centres, the image resized with it."""
        if not np.isfinite(s) or s <= 0:
            raise InvalidInputError(f"scale must be a positive number, got {s}")
        if s == 1:
            return self
        w, h = self.size
        size = (max(1, round(w * s)), max(1, round(h * s)))
        sx, sy = size[0] / w, size[1] / h
        K = self.K.copy()
        K[0, 0] *= sx; K[0, 1] *= sx; K[1, 1] *= sy
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        pixels = None
        if self.pixels is not None:
            import cv2

            interp = cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR
            pixels = cv2.resize(self.pixels, size, interpolation=interp)
        return replace(self, camera=Camera(K, self.camera.dist, size), pixels=pixels, scale=self.scale * s)


@dataclass(frozen=True, eq=False)
class Scene:
    """Views in one world frame.

    Attributes:
        views: the views, in file order (at least two).
        points: (N, 3) sparse world points (from a COLMAP model or given), or None.
        depth_range: a (near, far) z-depth range for every view, or None to derive it from ``points``.
        format: the format the scene was read from (``middlebury``, ``strecha``, ``colmap``, ``json``) or ``memory``.
        root: the folder it was read from, or None.
    """

    views: tuple[View, ...]
    points: np.ndarray | None = None
    depth_range: tuple[float, float] | None = None
    format: str = "memory"
    root: Path | None = None

    def __post_init__(self):
        views = tuple(self.views)
        if len(views) < 2:
            raise InvalidInputError(f"a multi-view scene needs at least two views, got {len(views)}")
        names = [v.name for v in views]
        if len(set(names)) != len(names):
            raise InvalidInputError("view names must be unique; duplicates: "
                                    + ", ".join(sorted({n for n in names if names.count(n) > 1})))
        object.__setattr__(self, "views", views)
        if self.points is not None:
            p = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
            object.__setattr__(self, "points", p[np.isfinite(p).all(axis=1)])
        if self.depth_range is not None:
            object.__setattr__(self, "depth_range", check_depth_range(self.depth_range))

    def __len__(self) -> int:
        return len(self.views)

    def index(self, name: str) -> int:
        """The index of the view called ``name`` (file name or stem)."""
        for i, v in enumerate(self.views):
            if name in (v.name, v.stem):
                return i
        raise InvalidInputError(f"no view named {name!r}; the scene has {', '.join(v.name for v in self.views)}")

    def scaled(self, s: float) -> "Scene":
        """Every view scaled by ``s`` (see :meth:`View.scaled`); points and depth range unchanged."""
        return replace(self, views=tuple(v.scaled(s) for v in self.views))

    def with_depth_range(self, near: float, far: float) -> "Scene":
        return replace(self, depth_range=check_depth_range((near, far)))

    def depth_range_of(self, i: int, margin: float = 0.1) -> tuple[float, float]:
        """The z-depth range to search in view ``i``: the given ``depth_range``, or the 1st-99th percentile of the
        depths of the sparse points in front of the view and inside its image, widened by ``margin`` (relative)."""
        if self.depth_range is not None:
            return self.depth_range
        if self.points is None or len(self.points) == 0:
            raise InvalidInputError("the scene has no sparse points and no depth range; give one "
                                    "(--depth-range NEAR,FAR)")
        view = self.views[i]
        uv, z = view.project(self.points)
        w, h = view.size
        inside = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
        if inside.sum() < 3:
            raise InvalidInputError(f"view {view.name} sees fewer than 3 sparse points; give a depth range "
                                    "(--depth-range NEAR,FAR)")
        near, far = np.percentile(z[inside], [1, 99])
        return float(near * (1 - margin)), float(far * (1 + margin))


def check_depth_range(depth_range) -> tuple[float, float]:
    """Check (near, far): finite, 0 < near < far; return it as floats."""
    try:
        near, far = (float(v) for v in depth_range)
    except (TypeError, ValueError):
        raise InvalidInputError(f"a depth range is two numbers NEAR,FAR; got {depth_range!r}") from None
    if not (np.isfinite(near) and np.isfinite(far)) or near <= 0 or far <= near:
        raise InvalidInputError(f"the depth range must satisfy 0 < near < far; got near={near:g}, far={far:g}")
    return near, far


def gray_image(image: np.ndarray) -> np.ndarray:
    """An image as float32 gray in [0, 1]: :func:`stereodepth.images.to_gray`'s channel mean on the unit scale,
    with float images read on [0, 1] and integer ones on their full scale."""
    from ..images import to_gray

    value_range = (0.0, 1.0) if image.dtype.kind == "f" else None
    return to_gray(image, weights="mean", value_range=value_range, unit=True)