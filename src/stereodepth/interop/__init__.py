"""Conversions to and from other 3D libraries (each behind its extra) and TSDF fusion of depth sequences.

- :mod:`stereodepth.interop.open3d`: clouds, meshes, depth / RGB-D images and pinhole cameras to and from Open3D
  (``pip install "stereodepth[open3d]"``), with the conventions converted (NaN against 0 = no depth, scene units
  against a depth scale, the camera frame).
- :mod:`stereodepth.interop.frames`: depth sequences with known poses (an MVS output folder, an RGB-D folder, a
  stereo video's frames) and the TUM trajectory format of their poses.
- :mod:`stereodepth.interop.tsdf`: TSDF volume integration of such a sequence into one mesh (Curless & Levoy
  1996), through Open3D's ``VoxelBlockGrid`` (its legacy ``ScalableTSDFVolume`` misplaces
  blocks for float depths in 0.20).

Nothing is imported here at load time: ``stereodepth.interop.to_open3d`` and ``from_open3d`` are looked up on
first use, so importing the package never needs an extra.
"""

from __future__ import annotations

_LAZY = {"to_open3d": "open3d", "from_open3d": "open3d", "fuse_tsdf": "tsdf"}


def __getattr__(name: str):
    if name in _LAZY:
        from importlib import import_module

        return getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = sorted(_LAZY)
