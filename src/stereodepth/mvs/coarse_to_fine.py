"""Coarse-to-fine multi-view PatchMatch: each level's planes start the next, finer level (Xu & Tao, "Multi-scale
geometric consistency guided multi-view stereo" (ACMM), CVPR 2019).

The coarsest level (the scene scaled by 2^-(levels-1)) runs the full PatchMatch (photometric pass from random
planes, then the geometric pass); every finer level doubles the resolution, starts each view from its coarser
planes and runs ``fine_iterations`` photometric iterations (default 1), then ``fine_geometric_iterations``
geometric ones (default 0), whose forward-backward term is measured against this level's photometric maps of the
sources (or, with no fine photometric iteration, their coarser maps, upsampled). ACMM runs the geometric pass at
every level; here one photometric iteration at the finer levels was as accurate on fountain-P11 and cheaper.

A plane moves to the finer grid unchanged: normals are camera-frame (the same at any image scale) and the plane through the coarse pixel's 3D point
``X = z_c K_c⁻¹ (x_c, y_c, 1)`` with normal n meets the fine pixel's ray ``r_f = K_f⁻¹ (x_f, y_f, 1)`` at

    z_f = z_c (n · K_c⁻¹ (x_c, y_c, 1)) / (n · r_f),

(x_c, y_c) the coarse pixel nearest to the fine one, so a slanted surface upsamples without steps (ACMM smooths
with a joint-bilateral upsampling instead; the nearest plane carried along the ray was enough here).

:func:`run_level` runs one level's passes (mvs/patchmatch.py's steps) and :func:`coarser_maps` the coarser
levels, in memory, for :func:`~stereodepth.mvs.patchmatch.patchmatch_into`.
"""

from __future__ import annotations

import numpy as np

from .maps import DepthNormal
from .scene import Scene, View


def _nearest(n_fine: int, n_coarse: int) -> np.ndarray:
    """Index of the nearest coarse pixel centre of each fine pixel (pixel centres at integer coordinates)."""
    return np.clip(np.round((np.arange(n_fine) + 0.5) * n_coarse / n_fine - 0.5), 0, n_coarse - 1).astype(np.int64)


def upsample_planes(coarse: View, fine: View, maps: DepthNormal) -> DepthNormal:
    """``maps`` of view ``coarse`` on the pixel grid of ``fine`` (the same camera at another resolution): each fine
    pixel takes the plane of its nearest coarse pixel, its depth carried along the fine pixel's ray (formula
    above; the coarse depth where the ray grazes the plane); the cost is copied. NaN stays NaN."""
    (wf, hf), (wc, hc) = fine.size, coarse.size
    xs, ys = _nearest(wf, wc), _nearest(hf, hc)
    depth = maps.depth[ys[:, None], xs[None, :]].astype(np.float64)
    normal = maps.normal[ys[:, None], xs[None, :]].astype(np.float64)
    Kc, Kf = np.linalg.inv(coarse.K), np.linalg.inv(fine.K)
    xc, yc = np.meshgrid(xs, ys)
    xf, yf = np.meshgrid(np.arange(wf, dtype=np.float64), np.arange(hf, dtype=np.float64))
    rc = np.stack([Kc[0, 0] * xc + Kc[0, 1] * yc + Kc[0, 2], Kc[1, 1] * yc + Kc[1, 2], np.ones_like(depth)], -1)
    rf = np.stack([Kf[0, 0] * xf + Kf[0, 1] * yf + Kf[0, 2], Kf[1, 1] * yf + Kf[1, 2], np.ones_like(depth)], -1)
    num, den = (normal * rc).sum(-1), (normal * rf).sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = depth * num / den
    z = np.where((den < -1e-6) & (z > 0), z, depth)
    cost = None if maps.cost is None else maps.cost[ys[:, None], xs[None, :]]
    return DepthNormal(z.astype(np.float32), normal.astype(np.float32), cost, list(maps.sources))


def level_scale(levels: int, level: int) -> float:
    """The image scale of ``level`` (0 = the coarsest) of ``levels``: 2^-(levels - 1 - level)."""
    return 0.5 ** (levels - 1 - level)


def with_sources(views: list[int], todo: list[int], sources: dict) -> list[int]:
    """The views of ``views`` in ``todo`` or a source (``sources``: view -> its sources) of one in it."""
    need = set(todo) | {s for i in todo for s in sources[i] if s in sources}
    return [i for i in views if i in need]


def coarser_maps(scene: Scene, params, level: int, views, sources, ranges, todo, progress, steps):
    """(the scene at half the resolution of ``scene``, view -> its unfiltered final maps of level ``level`` - 1)
    for ``todo`` and their sources, computed in memory. ``steps``: as for :func:`run_level`."""
    from .distributed import run_local
    from .workspace import FINAL, MemoryStore

    coarse = scene.scaled(0.5)
    need = with_sources(views, todo, sources)
    prior = (coarser_maps(coarse, params, level - 1, views, sources, ranges, need, progress, steps)
             if level > 1 else None)
    store = MemoryStore(coarse)
    run_level(store, params, level - 1, None, views, need, sources, ranges, prior, progress, run_local, True, steps)
    return coarse, {i: store.load(FINAL, i) for i in need}


def run_level(store, params, level: int, top: int | None, views, todo, sources, ranges, prior, progress,
              run_pass, unfiltered: bool, steps) -> None:
    """The passes of level ``level`` (``top``: the finest, None for a coarser one) for ``todo`` into ``store``
    (FINAL; FIRST for the photometric pass before a geometric one). ``prior``: (coarser scene, its maps) or None
    at level 0. ``steps``: PatchMatch's (photometric_step, geometric_step) of mvs/patchmatch.py, given by its
    caller so that this module, which patchmatch.py calls, does not import it back."""
    from functools import partial

    from .workspace import FINAL, FIRST

    photometric_step, geometric_step = steps
    geometric = (params.geometric_iterations if level == 0 else params.fine_geometric_iterations) > 0
    photometric = level == 0 or params.fine_iterations > 0
    prefix = "" if level == top else "coarse "
    if photometric:
        need = with_sources(views, todo, sources) if geometric else todo
        first = [i for i in need if not store.done(FIRST if geometric else FINAL, i)]
        run_pass(store, prefix + "photometric", views, first,
                 partial(photometric_step, params, sources, ranges, geometric, level=level, prior=prior,
                         unfiltered=unfiltered), progress)
    if geometric:
        run_pass(store, prefix + "geometric", views, todo,
                 partial(geometric_step, params, sources, ranges, level=level,
                         prior=None if photometric else prior, unfiltered=unfiltered), progress)
