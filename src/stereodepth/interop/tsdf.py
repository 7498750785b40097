"""TSDF fusion: a sequence of depth maps with known poses integrated into one truncated signed distance volume,
and its zero level set extracted as a triangle mesh (the ``open3d`` extra).

Curless & Levoy ("A volumetric method for building complex models from range images", SIGGRAPH 1996); the
real-time form of Newcombe et al. (KinectFusion, ISMAR 2011). Every voxel x seen by frame k at pixel
u = π(K (R_k x + t_k)) gets the signed distance along the ray, truncated to the band ±τ and scaled to [−1, 1],

    f_k(x) = clamp((D_k(u) − z_k(x)) / τ, −1, 1),    kept only where D_k(u) − z_k(x) ≥ −τ

(z_k(x) the voxel's depth in the camera, D_k the measured depth; beyond −τ the voxel is hidden and left alone),
and the volume holds the running weighted mean F(x) = Σ w_k f_k(x) / Σ w_k (w_k = 1). The surface is F = 0, cut
out by marching cubes (Lorensen & Cline 1987) where at least ``min_weight`` frames saw the voxel.

Open3D does the work on a hash of 16³-voxel blocks allocated where the depths fall (Nießner et al., "Real-time 3D
reconstruction at scale using voxel hashing", ToG 2013), so memory grows with the surface area, not the bounding
box. The block hash is Open3D's ``VoxelBlockGrid``, the successor of its legacy ``ScalableTSDFVolume`` (the same
hashed blocks): in Open3D 0.20 the legacy volume allocates its blocks from the depths divided by 1000 when the
depth image is float (its point-cloud helper now scales float images too), so it integrates nothing farther
than about 16 voxels from the camera; ``VoxelBlockGrid`` takes the depth scale as an argument (1 here: depths
in scene units). Frames go to it with NaN turned into Open3D's 0 = no depth and our world-to-camera pose as its
extrinsic (:mod:`stereodepth.interop.open3d`).

Example::

    from stereodepth.interop.frames import read_sequence
    from stereodepth.interop.tsdf import fuse_tsdf, default_voxel, write_mesh
    seq = read_sequence("fountain_mvs")
    mesh = fuse_tsdf(seq, voxel=default_voxel(seq))
    write_mesh("mesh.ply", mesh)
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

import numpy as np

from ..errors import FileFormatError, InvalidInputError
from .frames import Frame
from .open3d import Mesh, extrinsic, from_open3d, require_open3d


def default_voxel(frames, *, pixels: float = 1.5, samples: int = 8) -> float:
    """A voxel of ``pixels`` times the median pixel footprint z / f, taken over up to ``samples`` frames spread
    along the sequence (a frame's footprint: its median valid depth over its focal length)."""
    n = len(frames)
    if n == 0:
        raise InvalidInputError("no frames to fuse")
    footprints = []
    for i in np.unique(np.linspace(0, n - 1, min(samples, n)).round().astype(int)):
        f = frames.frame(int(i)) if hasattr(frames, "frame") else frames[int(i)]
        z = f.depth[np.isfinite(f.depth)]
        if z.size:
            footprints.append(np.median(z) / np.sqrt(f.K[0, 0] * f.K[1, 1]))
    if not footprints:
        raise InvalidInputError("the frames hold no valid depth: nothing to fuse")
    return float(pixels * np.median(footprints))


def fuse_tsdf(frames: Iterable[Frame], *, voxel: float, trunc: float | None = None,
              depth_max: float | None = None, min_weight: float = 1.0, color: bool = True,
              block_count: int = 1024, progress=None) -> Mesh:
    """Integrate ``frames`` (:class:`stereodepth.interop.frames.Frame`, e.g. a :class:`DepthSequence`) into a
    hashed TSDF volume and extract its mesh.

    Parameters:
        voxel: the voxel edge, in scene units (:func:`default_voxel` suggests one).
        trunc: τ, the half-width of the truncation band (default 4 voxels); it must exceed the depth noise.
        depth_max: depths beyond this are ignored (default: all).
        min_weight: the surface is extracted where at least this many frames saw it (default 1).
        color: integrate the frames' colours when every frame has one (the mesh gets vertex colours).
        block_count: the block hash's capacity in 16³-voxel blocks; when a frame needs more, the integration
            starts again with twice what it needs (Open3D's grid cannot grow in place).
        progress: called as ``progress(frames_done)`` after each frame.

    Returns the :class:`stereodepth.interop.open3d.Mesh` (vertices in the frames' world frame, with normals).
    Raises InvalidInputError for bad options or when no surface comes out.
    """
    o3d = require_open3d()
    if not np.isfinite(voxel) or voxel <= 0:
        raise InvalidInputError(f"the voxel size must be a positive number, got {voxel}")
    trunc = 4.0 * voxel if trunc is None else trunc
    if not np.isfinite(trunc) or trunc <= voxel:
        raise InvalidInputError(f"the truncation band ({trunc:g}) must be wider than one voxel ({voxel:g})")
    if depth_max is not None and (not np.isfinite(depth_max) or depth_max <= 0):
        raise InvalidInputError(f"the maximum depth must be a positive number, got {depth_max}")
    if not np.isfinite(min_weight) or min_weight <= 0:
        raise InvalidInputError(f"the minimum weight must be a positive number of frames, got {min_weight}")
    if hasattr(frames, "color_paths"):  # a DepthSequence: its colours are known before loading
        has_color = color and len(frames.color_paths) == len(frames) and None not in frames.color_paths
    else:
        frames = list(frames)
        has_color = color and all(f.color is not None for f in frames)
    capacity = int(block_count)
    while True:  # Open3D's block hash cannot grow under a grid: start again with room enough
        grid, count, needed = _integrate(o3d, frames, float(voxel), float(trunc / voxel), depth_max, has_color,
                                         capacity, progress)
        if needed <= capacity:
            break
        capacity = 2 * needed
    if count == 0:
        raise InvalidInputError("no frames to fuse")
    try:
        # Open3D keeps the voxels whose weight is above the threshold; weights count frames
        mesh = grid.extract_triangle_mesh(weight_threshold=float(min_weight) - 0.5).to_legacy()
    except RuntimeError:  # Open3D raises on an empty surface
        mesh = o3d.geometry.TriangleMesh()
    if len(mesh.triangles) == 0:
        raise InvalidInputError(f"TSDF fusion of {count} frames gave no surface: check the poses, or widen the "
                                f"voxel ({voxel:g}) or the truncation band ({trunc:g}), or lower --min-weight")
    mesh.compute_vertex_normals()
    return from_open3d(mesh)


def _integrate(o3d, frames, voxel: float, mult: float, depth_max, has_color: bool, capacity: int, progress):
    """(grid, frames integrated, blocks needed): stops at the first frame that needs more than ``capacity``."""
    import open3d.core as o3c

    names, dtypes, channels = ["tsdf", "weight"], [o3c.float32, o3c.float32], [1, 1]
    if has_color:
        names.append("color"); dtypes.append(o3c.float32); channels.append(3)
    grid = o3d.t.geometry.VoxelBlockGrid(attr_names=names, attr_dtypes=dtypes, attr_channels=channels,
                                         voxel_size=voxel, block_resolution=16, block_count=capacity,
                                         device=o3c.Device("CPU:0"))
    far = float(depth_max) if depth_max is not None else float("inf")
    count = 0
    for frame in frames:
        z = np.asarray(frame.depth, dtype=np.float32)
        valid = np.isfinite(z) & (z > 0) & (z <= far)
        count += 1
        if not valid.any():
            continue
        depth = o3d.t.geometry.Image(o3c.Tensor(np.where(valid, z, 0).astype(np.float32)))  # 0 = no depth
        K = o3c.Tensor(np.asarray(frame.K, dtype=np.float64))
        E = o3c.Tensor(extrinsic(frame.R, frame.t))
        zmax = float(z[valid].max()) * 1.001
        blocks = grid.compute_unique_block_coordinates(depth, K, E, 1.0, zmax, trunc_voxel_multiplier=mult)
        table = grid.hashmap()
        if table.size() + len(blocks) > capacity:
            return grid, count, table.size() + len(blocks)
        if has_color:
            rgb = o3d.t.geometry.Image(o3c.Tensor(np.asarray(frame.color, np.float32) / 255.0))
            grid.integrate(blocks, depth, rgb, K, K, E, 1.0, zmax, trunc_voxel_multiplier=mult)
        else:
            grid.integrate(blocks, depth, K, E, 1.0, zmax, trunc_voxel_multiplier=mult)
        if progress is not None:
            progress(count)
    return grid, count, grid.hashmap().size()


def write_mesh(path: str | os.PathLike, mesh: Mesh) -> Path:
    """Write ``mesh`` as a binary PLY (with its vertex colours and normals), atomically."""
    from ..io.atomic import atomic_path
    from .open3d import to_open3d

    o3d = require_open3d()
    with atomic_path(path) as tmp:
        if not o3d.io.write_triangle_mesh(str(tmp), to_open3d(mesh), write_ascii=False, compressed=False):
            raise FileFormatError(f"Open3D could not write the mesh {path}")
    return Path(path)


__all__ = ["default_voxel", "fuse_tsdf", "write_mesh"]
