"""Method dispatch of the MVS job: which methods there are, what their options and their workspace key are, and
computing every view's depth and normal maps with one of them into a store (a workspace on disk or memory).

- ``patchmatch``: mvs/patchmatch.py, per view, resumable (each pass's maps are kept in the store);
- ``planesweep``: mvs/plane_sweep.py, per view, resumable; normals from the depth (geometry/normals.py);
- ``voxels``: voxel colouring or space carving (mvs/voxel_colouring.py) of the whole scene at once, then
  z-buffered maps per view (mvs/zbuffer.py); recomputed on every run (one global model, no per-view state);
- ``mvsnet``: the learned cost volume (stereodepth.learned.mvsnet, the ``[learned]`` extra) with the checkpoint
  ``weights``, per view, resumable; depths whose photometric confidence is below ``min_confidence`` are dropped
  before the same fusion; normals from the depth.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

from ..errors import InvalidInputError
from .scene import Scene, check_depth_range

METHODS = ("patchmatch", "planesweep", "voxels", "mvsnet")


def methods() -> tuple[str, ...]:
    """The MVS methods: patchmatch, planesweep, voxels and mvsnet."""
    return METHODS


def default_sources(method: str) -> int:
    """Source views per reference view when none is given: 5 for PatchMatch, 4 for the other methods. With 4,
    PatchMatch's choice of the last source is often a near tie decided by which sparse points a scene has
    (fountain-P11's view 9 scored 85 % or 97 % within 1 % by that choice alone); a fifth source makes the
    depth maps depend less on it (benchmarks/RESULTS.md, the coordinator's issue 24 measurements)."""
    return 5 if method == "patchmatch" else 4


def check_method(method: str, n_sources: int, **params) -> None:
    if method not in METHODS:
        raise InvalidInputError(f"unknown MVS method {method!r}; choose one of {', '.join(METHODS)}")
    if n_sources < 1:
        raise InvalidInputError(f"--views must be >= 1, got {n_sources}")
    if method == "mvsnet":
        from pathlib import Path

        weights = params.get("weights")
        if weights is None or not Path(weights).is_file():
            raise InvalidInputError(f"--method mvsnet needs --weights FILE (an MVSNet checkpoint in MVSNet_pytorch's "
                                    f"layout, e.g. from stereodepth.learned.train_mvsnet); got {weights!r}")
        n = _mvsnet_options(params)["n_depths"]
        if n < 8 or n % 8:
            raise InvalidInputError(f"mvsnet n_depths must be a multiple of 8, got {n}")


def _mvsnet_options(params: dict) -> dict:
    return {"n_depths": int(params.get("n_depths", 128)),
            "min_confidence": float(params.get("min_confidence", 0.3))}


def mvsnet_step(n_sources: int, depth_range, weights: str, opts: dict, store, i: int) -> None:
    """View ``i``'s MVSNet depth (NaN below the confidence threshold), and normals from it, into ``store``."""
    import numpy as np

    from ..learned.mvsnet import load_mvsnet, predict_depth
    from ..model_cache import MODELS, file_key
    from .maps import DepthNormal
    from ..geometry.normals import normals_from_depth
    from .view_selection import select_source_views
    from .workspace import FINAL

    scene, v = store.scene, store.scene.views[i]
    model = MODELS.get(("mvsnet", file_key(weights)), lambda: load_mvsnet(weights))
    src = select_source_views(scene, i, n_sources)
    near, far = check_depth_range(depth_range) if depth_range is not None else scene.depth_range_of(i)
    depth, confidence = predict_depth(model, scene, i, src, near, far, opts["n_depths"])
    depth = np.where(confidence >= opts["min_confidence"], depth, np.nan).astype(np.float32)
    store.save(FINAL, i, DepthNormal(depth, normals_from_depth(v.K, depth), None, src))


def patchmatch_params(n_sources: int, memory_budget: int | None = None, **params):
    """The :class:`~stereodepth.mvs.patchmatch.PatchMatchParams` of a job (``best_k`` at most ``n_sources``)."""
    from .patchmatch import PatchMatchParams

    params = dict(params)
    return PatchMatchParams(n_sources=n_sources, best_k=min(params.pop("best_k", 2), n_sources),
                            memory_budget=memory_budget, **params)


def _planesweep_options(params: dict) -> dict:
    return {"best_k": params.get("best_k"), "n_depths": params.get("n_depths", 128),
            "measure": params.get("measure", "zncc"), "max_cost": params.get("max_cost", 0.6)}


def dense_key(scene: Scene, method: str, n_sources: int, depth_range=None, **params) -> dict:
    """What a run's maps depend on (the workspace's key.json): scene, method, options and code version. The
    memory budget changes no result and is left out."""
    from ..geometry import normals
    from . import homography, scene as scene_module, view_selection
    from .workspace import code_version, scene_key

    if method == "patchmatch":
        from . import patchmatch, patchmatch_cost, patchmatch_kernels

        opts = dataclasses.asdict(patchmatch_params(n_sources, None, **params))
        opts.pop("memory_budget")
        modules = [patchmatch, patchmatch_cost, patchmatch_kernels]
    elif method == "planesweep":
        from . import plane_sweep

        opts = {"n_sources": n_sources, **_planesweep_options(params)}
        modules = [plane_sweep, normals]
    elif method == "mvsnet":
        from ..io.checksum import sha256_file
        from ..learned import mvsnet

        opts = {"n_sources": n_sources, "weights": sha256_file(params["weights"]), **_mvsnet_options(params)}
        modules = [mvsnet, normals]
    else:
        from . import voxel_colouring, zbuffer

        opts, modules = {}, [voxel_colouring, zbuffer, normals]
    ranges = {}
    if method != "voxels":
        ranges = {i: (check_depth_range(depth_range) if depth_range is not None else scene.depth_range_of(i))
                  for i in range(len(scene))}
    return {"method": method, "options": opts, "scene": scene_key(scene, ranges),
            "code": code_version([*modules, homography, view_selection, scene_module])}


def planesweep_step(n_sources: int, depth_range, opts: dict, store, i: int) -> None:
    """View ``i``'s plane-sweep depth, and normals from it, into ``store``."""
    from ..geometry.normals import normals_from_depth
    from .maps import DepthNormal
    from .plane_sweep import plane_sweep_depth
    from .view_selection import select_source_views
    from .workspace import FINAL

    scene, v = store.scene, store.scene.views[i]
    src = select_source_views(scene, i, n_sources)
    depth = plane_sweep_depth(scene, i, src, depth_range=depth_range,
                              best_k=opts["best_k"] and min(opts["best_k"], len(src)),
                              n_depths=opts["n_depths"], measure=opts["measure"], max_cost=opts["max_cost"])
    store.save(FINAL, i, DepthNormal(depth, normals_from_depth(v.K, depth), None, src))


def dense_maps(store, method: str, n_sources: int | None = None, depth_range=None,
               progress: Callable[[str, int], None] | None = None, memory_budget: int | None = None,
               run_pass=None, **params):
    """Every view's depth and normal maps with ``method`` into ``store`` (views it already holds are skipped).
    ``run_pass`` runs a pass's views (mvs/distributed.py; default: here, in order). Returns the voxel method's
    cloud, else None."""
    n_sources = default_sources(method) if n_sources is None else n_sources
    from functools import partial

    from .distributed import run_local
    from .workspace import FINAL

    check_method(method, n_sources, **params)
    scene = store.scene
    if method == "patchmatch":
        from .patchmatch import patchmatch_into

        patchmatch_into(store, patchmatch_params(n_sources, memory_budget, **params), depth_range=depth_range,
                        progress=progress, run_pass=run_pass)
        return None
    if method == "voxels":
        from .maps import DepthNormal
        from .zbuffer import voxel_maps

        depths, normals, cloud = voxel_maps(scene, progress)
        for i in depths:
            store.save(FINAL, i, DepthNormal(depths[i], normals[i], None, []))
        store.finish()
        return cloud
    views = list(range(len(scene)))
    todo = [i for i in views if not store.done(FINAL, i)]
    if method == "mvsnet":
        step = partial(mvsnet_step, n_sources, depth_range, str(params["weights"]), _mvsnet_options(params))
    else:
        step = partial(planesweep_step, n_sources, depth_range, _planesweep_options(params))
    (run_pass or run_local)(store, method, views, todo, step, progress)
    store.finish()
    return None
