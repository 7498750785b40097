"""Per-view depth and normal maps that carry their camera, instead of index-keyed dicts of raw arrays.

A :class:`DepthMap` is a z-depth image (H, W) float32, NaN = no depth, seen by ``view`` (a :class:`~stereodepth.mvs.
scene.View` whose camera is at the map's resolution: pixel (x, y) is the ray ``K⁻¹ (x, y, 1)``); a
:class:`NormalMap` holds unit normals (H, W, 3) float32 in that view's camera frame, pointing towards the camera,
NaN = none. Both are plain frozen dataclasses; the arrays are not copied.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from .scene import Scene, View


def _check(view: View, array: np.ndarray, channels: int, what: str) -> np.ndarray:
    a = np.asarray(array)
    w, h = view.size
    want = (h, w) if channels == 1 else (h, w, channels)
    if a.shape != want:
        raise InvalidInputError(f"{what} of {view.name} is {a.shape}, its camera wants {want}")
    return a.astype(np.float32, copy=False)


# DepthMap and NormalMap are alike in shape (a view, its checked array, the view's name) but stay two types: the
# workspaces and the COLMAP dense I/O keep the two kinds apart (depth_maps / normal_maps), and each has its own
# channel count (1 or 3) and its own conversion (points() to world points, world() to world normals).
@dataclass(frozen=True, eq=False)
class DepthMap:
    """A z-depth map and the view it belongs to (see the module docstring)."""
    view: View
    depth: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "depth", _check(self.view, self.depth, 1, "depth map"))

    @property
    def name(self) -> str:
        return self.view.name

    def points(self) -> np.ndarray:
        """World points (N, 3) of the pixels with depth, in row-major pixel order."""
        X = self.view.backproject(self.depth)
        return X[np.isfinite(self.depth) & (self.depth > 0)]


# alike in shape to DepthMap on purpose (why: above DepthMap)
@dataclass(frozen=True, eq=False)
class NormalMap:
    """Camera-frame unit normals (H, W, 3) and the view they belong to (see the module docstring)."""
    view: View
    normal: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "normal", _check(self.view, self.normal, 3, "normal map"))

    @property
    def name(self) -> str:
        return self.view.name

    def world(self) -> np.ndarray:
        """The normals in the world frame, Rᵀ n per pixel."""
        return self.normal @ self.view.R


def depth_maps_of(scene: Scene, depths: dict) -> list[DepthMap]:
    """Wrap ``depths`` (view index -> (H, W) array, as mvs/run.py's results) as DepthMaps of ``scene``'s views."""
    return [DepthMap(scene.views[i], d) for i, d in sorted(depths.items())]


def normal_maps_of(scene: Scene, normals: dict) -> list[NormalMap]:
    """Wrap ``normals`` (view index -> (H, W, 3) array) as NormalMaps of ``scene``'s views."""
    return [NormalMap(scene.views[i], n) for i, n in sorted(normals.items())]


@dataclass
class DepthNormal:
    """One view's result: z-depth (H, W) float32 (NaN = none), normal (H, W, 3) float32 in the camera frame
    (NaN where depth is NaN), cost (H, W) float32, and the source views used."""
    depth: np.ndarray
    normal: np.ndarray
    cost: np.ndarray
    sources: list[int]
