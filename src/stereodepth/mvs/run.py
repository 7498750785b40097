"""The ``stereodepth mvs`` job as a function: a scene in; every view's depth and normal maps, the cameras at the
run's resolution, a fused point cloud, a montage (and a mesh) out.

With an output folder, the maps go into its workspace (mvs/workspace.py) as each view finishes, so memory is
bounded by ``memory_budget`` for the whole scene and a rerun after a crash resumes; the method dispatch is in
mvs/methods.py, the voxel method's z-buffering in mvs/zbuffer.py, the montage in mvs/montage.py and the summary
outputs in mvs/outputs.py.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Mapping

from ..errors import InvalidInputError
from .maps import DepthMap, NormalMap
from .methods import METHODS, check_method, default_sources, dense_key, dense_maps, methods  # noqa: F401  (the job's API)
from .scene import Scene
from .zbuffer import zbuffer_depth  # noqa: F401


@dataclass
class MVSResult:
    """A run's maps (view index -> z-depth / camera-frame normal arrays, loaded on demand from the workspace),
    the fused cloud, the seconds per stage and the store that holds the maps."""
    depths: Mapping
    normals: Mapping
    cloud: object
    seconds: dict = field(default_factory=dict)
    store: object = None

    def depth_map(self, i: int) -> DepthMap:
        return DepthMap(self.store.scene.views[i], self.depths[i])

    def normal_map(self, i: int) -> NormalMap:
        return NormalMap(self.store.scene.views[i], self.normals[i])


def check_min_views(scene: Scene, method: str, min_views: int) -> None:
    """Refuse a ``min_views`` that fusion can never reach (more than the scene's views)."""
    if min_views < 1:
        raise InvalidInputError(f"--min-views must be >= 1, got {min_views}")
    if method != "voxels" and min_views > len(scene):
        raise InvalidInputError(f"--min-views {min_views} is more than the scene's {len(scene)} views; "
                                f"give at most {len(scene)}")


def cache_budget(scene: Scene, method: str, n_sources: int, memory_budget: int | None, **params) -> int | None:
    """The bytes the map cache may hold: the budget less one view's PatchMatch arrays (None: no limit)."""
    if memory_budget is None:
        return None
    need = 0
    if method == "patchmatch":
        from .methods import patchmatch_params
        from .patchmatch import estimate_bytes

        p = patchmatch_params(n_sources, memory_budget, **params)
        need = max(estimate_bytes(scene, i, n_sources, *p.window(v.size)) for i, v in enumerate(scene.views))
    return max(memory_budget - need, 0)


def compute(scene: Scene, method: str = "patchmatch", n_sources: int | None = None, depth_range=None,
            min_views: int = 3, progress: Callable[[str, int], None] | None = None, out=None,
            memory_budget: int | None = None, workers: int | None = None, scheduler: str | None = None,
            client=None, **params) -> MVSResult:
    """Depth and normal maps for every view of ``scene`` with ``method``, then fusion. With ``out``, the maps
    are written into its workspace as each view is done and views finished by an earlier run with the same
    inputs are skipped; ``memory_budget`` (bytes) bounds the per-view arrays and the cache of images and maps
    (in each worker). ``workers`` (a LocalCluster of that many processes), ``scheduler`` (a Dask scheduler's
    address) or ``client`` (your own Dask Client) compute the views of each pass on Dask (mvs/distributed.py);
    they need ``out`` on a folder every worker can reach."""
    from .cache import LRUCache
    from .fusion import fuse
    from .workspace import MemoryStore, Workspace

    n_sources = default_sources(method) if n_sources is None else n_sources
    check_method(method, n_sources, **params)
    check_min_views(scene, method, min_views)
    distributed = workers is not None or scheduler is not None or client is not None
    if distributed and (out is None or method == "voxels"):
        raise InvalidInputError("views on Dask (--workers, --scheduler) need an output folder and --method "
                                "patchmatch or planesweep")
    if workers is not None and workers < 1:
        raise InvalidInputError(f"--workers must be >= 1, got {workers}")
    budget = cache_budget(scene, method, n_sources, memory_budget, **params)
    cache = LRUCache(budget)
    own = cluster = run_pass = None
    if distributed:
        from .distributed import DaskViews, connect

        if client is None:
            own, cluster = connect(scheduler, workers)  # an unreachable scheduler is refused before any work
        run_pass = DaskViews(client or own, budget)
    store = (MemoryStore(scene, cache) if out is None else
             Workspace(out, scene, dense_key(scene, method, n_sources, depth_range, **params), cache))
    t0 = time.perf_counter()
    try:
        cloud = dense_maps(store, method, n_sources, depth_range, progress, memory_budget, run_pass, **params)
    except BaseException:
        if out is not None:
            store.abandon()
        raise
    finally:
        for c in (own, cluster):
            if c is not None:
                c.close()
    t1 = time.perf_counter()
    depths, normals = store.depths(), store.normals()
    if cloud is None:
        cloud = fuse(scene, depths, normals if method == "patchmatch" else None, min_views=min_views, cache=cache)
    t2 = time.perf_counter()
    return MVSResult(depths, normals, cloud, {"depth": t1 - t0, "fusion": t2 - t1}, store)


def write_outputs(scene: Scene, result: MVSResult, out, mesh_depth: int | None = None,
                  mesh_trim: float = 7.0):
    """Write depth/<stem>.pfm, normal/<stem>.npy (unless ``result`` was computed into the workspace at ``out``),
    cameras/, fused.ply and depth_montage.png into ``out``; with ``mesh_depth``, also mesh.ply, the Poisson
    surface of the fused cloud at that octree depth and trim (:func:`stereodepth.mvs.mesh.poisson_mesh`).
    The summary outputs replace an earlier run's as a set (mvs/outputs.py)."""
    from pathlib import Path

    from .outputs import check_cloud, write_maps, write_summary
    from .workspace import check_output_folder

    out = check_output_folder(out)
    check_cloud(result.cloud)
    in_place = getattr(result.store, "out", None) is not None and Path(result.store.out).resolve() == out.resolve()
    if not in_place:
        out.mkdir(parents=True, exist_ok=True)
        write_maps(scene, result.depths, result.normals, out)
    return write_summary(scene, out, result.cloud, result.depths, mesh_depth, mesh_trim)
