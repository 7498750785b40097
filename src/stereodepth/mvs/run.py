"""The ``stereodepth mvs`` job as a function: a scene in, depth and normal maps per view, the cameras at the run's
resolution, a fused point cloud and a montage out. Everything is written into a staging folder beside ``out`` and
moved into ``out`` only when all of it succeeded, so a failed run leaves nothing half-written.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InvalidInputError
from .scene import Scene

METHODS = ("patchmatch", "planesweep")


@dataclass
class MVSResult:
    depths: dict
    normals: dict
    cloud: object
    seconds: dict = field(default_factory=dict)


def _voxels_available() -> bool:
    try:
        from . import voxel_colouring  # noqa: F401  (the voxel engineer's module, when present)
    except ImportError:
        return False
    return True


def methods() -> tuple[str, ...]:
    """The MVS methods available: patchmatch, planesweep, and voxels when mvs/voxel_colouring.py is present."""
    return METHODS + (("voxels",) if _voxels_available() else ())


def zbuffer_depth(view, points: np.ndarray, radius: float) -> np.ndarray:
    """The z-depth map of ``points`` (N, 3) seen by ``view``, each splatted as a square of its projected size
    ``f radius / z`` (at least one pixel), nearest point wins; NaN where none lands."""
    w, h = view.size
    depth = np.full((h, w), np.inf)
    uv, z = view.project(points)
    ok = z > 0
    uv, z = uv[ok], z[ok]
    half = np.maximum(np.ceil(view.K[0, 0] * radius / z - 0.5), 0).astype(int)
    for r in np.unique(half):
        sel = half == r
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                x = np.round(uv[sel, 0]).astype(int) + dx
                y = np.round(uv[sel, 1]).astype(int) + dy
                m = (x >= 0) & (x < w) & (y >= 0) & (y < h)
                np.minimum.at(depth, (y[m], x[m]), z[sel][m])
    depth[~np.isfinite(depth)] = np.nan
    return depth.astype(np.float32)


def _voxels(scene: Scene, progress):
    """Voxel colouring (or space carving when the cameras surround the box) from mvs/voxel_colouring.py; depth
    maps by z-buffering the coloured voxels, normals from them, the voxels as the cloud."""
    from . import voxel_colouring as vc
    from .fusion import PointCloud
    from .normals import normals_from_depth

    bounds = vc.scene_bounds(scene)
    try:
        model = vc.voxel_colouring(scene, bounds)
    except InvalidInputError:
        model = vc.space_carving(scene, bounds)
    pts, cols = model.points()
    depths, normals = {}, {}
    for i, v in enumerate(scene.views):
        depths[i] = zbuffer_depth(v, pts, 0.5 * model.size)
        normals[i] = normals_from_depth(v.K, depths[i])
        if progress:
            progress("voxels", i)
    centre = np.mean([v.center for v in scene.views], axis=0)
    n = centre - pts
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    cloud = PointCloud(pts.astype(np.float32), n.astype(np.float32), cols, np.ones(len(pts), np.int64))
    return depths, normals, cloud


def compute(scene: Scene, method: str = "patchmatch", n_sources: int = 4, depth_range=None,
            min_views: int = 3, progress: Callable[[str, int], None] | None = None, **params) -> MVSResult:
    """Depth and normal maps for every view of ``scene`` with ``method``, then fusion."""
    import time

    from .fusion import fuse
    from .normals import normals_from_depth

    if method not in methods():
        raise InvalidInputError(f"unknown MVS method {method!r}; choose one of {', '.join(methods())}")
    if n_sources < 1:
        raise InvalidInputError(f"--views must be >= 1, got {n_sources}")
    t0 = time.perf_counter()
    if method == "patchmatch":
        from .patchmatch import PatchMatchParams, patchmatch_scene

        p = PatchMatchParams(n_sources=n_sources, best_k=min(params.pop("best_k", 2), n_sources), **params)
        res = patchmatch_scene(scene, p, depth_range=depth_range, progress=progress)
        depths = {i: r.depth for i, r in res.items()}
        normals = {i: r.normal for i, r in res.items()}
    elif method == "voxels":
        depths, normals, cloud = _voxels(scene, progress)
    else:
        from .plane_sweep import plane_sweep_depth
        from .view_selection import select_source_views

        depths, normals = {}, {}
        for i, v in enumerate(scene.views):
            src = select_source_views(scene, i, n_sources)
            depths[i] = plane_sweep_depth(scene, i, src, depth_range=depth_range,
                                          best_k=params.get("best_k") and min(params["best_k"], len(src)),
                                          n_depths=params.get("n_depths", 128), measure=params.get("measure", "zncc"),
                                          max_cost=params.get("max_cost", 0.6))
            normals[i] = normals_from_depth(v.K, depths[i])
            if progress:
                progress("planesweep", i)
    t1 = time.perf_counter()
    if method == "voxels":
        return MVSResult(depths, normals, cloud, {"depth": t1 - t0, "fusion": 0.0})
    cloud = fuse(scene, depths, normals if method == "patchmatch" else None, min_views=min(min_views, len(scene)))
    t2 = time.perf_counter()
    return MVSResult(depths, normals, cloud, {"depth": t1 - t0, "fusion": t2 - t1})


def montage(scene: Scene, depths: dict, columns: int = 4, width: int = 240) -> np.ndarray:
    """Inverse-depth maps of all views, colourised on one shared scale, in a grid (uint8 RGB)."""
    import cv2

    from ..viz import colorize_disparity

    inv = {i: 1.0 / d for i, d in depths.items()}
    finite = np.concatenate([x[np.isfinite(x)] for x in inv.values()] or [np.zeros(1)])
    lo, hi = (np.percentile(finite, [1, 99]) if finite.size > 1 else (0.0, 1.0))
    tiles = []
    for i in sorted(inv):
        rgb = colorize_disparity(inv[i].astype(np.float32), vmin=float(lo), vmax=float(max(hi, lo + 1e-9)))
        h = max(1, round(rgb.shape[0] * width / rgb.shape[1]))
        tiles.append(cv2.resize(rgb, (width, h), interpolation=cv2.INTER_AREA))
    th = max(t.shape[0] for t in tiles)
    rows = (len(tiles) + columns - 1) // columns
    out = np.zeros((rows * th, min(columns, len(tiles)) * width, 3), np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, columns)
        out[r * th:r * th + t.shape[0], c * width:(c + 1) * width] = t
    return out


def write_outputs(scene: Scene, result: MVSResult, out, mesh_depth: int | None = None,
                  mesh_trim: float = 7.0) -> Path:
    """Write depth/<stem>.pfm, normal/<stem>.npy, cameras/, fused.ply and depth_montage.png into ``out``
    through a staging folder (see the module docstring); with ``mesh_depth``, also mesh.ply, the Poisson
    surface of the fused cloud at that octree depth and trim (:func:`stereodepth.mvs.mesh.poisson_mesh`)."""
    from ..io.atomic import atomic_write
    from ..io.images import write_image
    from ..io.pfm import write_pfm
    from .formats import write_cameras
    from .fusion import write_point_cloud

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"output {out} exists and is not a folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.partial-"))
    try:
        (stage / "depth").mkdir()
        (stage / "normal").mkdir()
        for i, d in result.depths.items():
            stem = scene.views[i].stem
            write_pfm(stage / "depth" / f"{stem}.pfm", d.astype(np.float32), invalid=np.nan)  # NaN: no depth
            atomic_write(stage / "normal" / f"{stem}.npy", lambda p, n=result.normals[i]: np.save(p, n))
        write_cameras(scene, stage / "cameras", scene.format if scene.format != "memory" else "json")
        if len(result.cloud) == 0:
            raise InvalidInputError("fusion kept no points: the depth maps do not agree; check the cameras, "
                                    "the depth range (--depth-range) or lower the required views")
        write_point_cloud(stage / "fused.ply", result.cloud)
        if mesh_depth is not None:
            from .mesh import poisson_mesh

            poisson_mesh(stage / "fused.ply", stage / "mesh.ply", depth=mesh_depth, trim=mesh_trim)
        write_image(stage / "depth_montage.png", montage(scene, result.depths))
        out.mkdir(exist_ok=True)
        for child in stage.iterdir():
            target = out / child.name
            if target.is_dir():
                shutil.rmtree(target)
            child.replace(target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return out
