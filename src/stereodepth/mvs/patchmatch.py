"""Multi-view PatchMatch stereo: a depth and a normal per pixel of every view (Schönberger, Zheng, Pollefeys &
Frahm, "Pixelwise view selection for unstructured multi-view stereo", ECCV 2016, DOI 10.1007/978-3-319-46487-9_31;
Galliani, Lasinger & Schindler, "Massively parallel multiview stereopsis by surface normal diffusion" (Gipuma),
ICCV 2015; Xu & Tao, "Multi-scale geometric consistency guided multi-view stereo" (ACMH/ACMM), CVPR 2019).

Each reference pixel p holds a plane (z-depth z, unit normal n facing the camera). Its cost against source s is
1 - NCC between the reference window and the source samples at ``H_s(z, n) q`` (homography of the plane,
mvs/homography.py), the NCC weighted bilaterally,

    w_q = exp(-|q - p|² / 2σ_s² - (I(q) - I(p))² / 2σ_c²),

and the pixel's cost is the mean of its best ``k`` source costs (per-pixel view selection, robust to occlusion),
leaving out sources more than a fixed gap worse than the best one (occluded there).
Planes start at random (inverse depth uniform in the range, normals within 80 degrees of the ray) and improve by
red-black checkerboard propagation (Gipuma: the planes of the 8 neighbours at distances 1 and 5 along rows and
columns, carried along this pixel's ray) and random refinement (a perturbed depth, a perturbed normal, both, and a
fresh plane; the perturbation halves every iteration). A geometric-consistency pass then repeats the iterations
with each source cost plus ``λ min(e_fb, e_max)``, ``e_fb`` the forward-backward reprojection error of p through
the source's depth map from the first pass. Optionally, a last pass gives the pixels where the neighbours' planes
disagree (creases, occluding edges) shiftable windows (Bobick & Intille, "Large occlusion stereo", IJCV 1999):
a plane's cost is the least over the windows centred on the pixel and shifted by the radius along the rows and
columns, so a pixel is judged on the side of its window that lies on its own surface. Pixels whose final
photometric cost exceeds ``max_cost`` become NaN. On large views the passes run coarse to fine (ACMM: the planes
of the scene at a quarter of the resolution start the finer levels; mvs/coarse_to_fine.py, ``levels``).

Normals are returned in the reference camera frame. Everything is deterministic (counter-based random numbers).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..cost.volume import DEFAULT_MEMORY_BUDGET, format_bytes
from ..errors import InvalidInputError, MemoryBudgetError
from .homography import relative_pose
from .maps import DepthNormal
from .scene import Scene, check_depth_range, gray_image

OFFSETS = np.array([[-1, 0], [1, 0], [0, -1], [0, 1], [-5, 0], [5, 0], [0, -5], [0, 5]], np.int64)


@dataclass(frozen=True)
class PatchMatchParams:
    """Parameters of multi-view PatchMatch.

    Attributes:
        n_sources: source views per reference view (default 5: see :func:`stereodepth.mvs.methods.default_sources`),
            chosen by mvs/view_selection.py.
        best_k: source costs averaged per pixel (default 2; at most ``n_sources``).
        radius: window radius in pixels; ``step``: window sampling step. Default (None): from the image,
            radius = its shorter side / 80 clipped to 2..5 (5 from 400 px, 3 at 240) and step 1 up to radius 3,
            else 2, so that the window covers about the same part of the surface at any scale (an 11x11 window
            on a 320x240 view spreads depth 3-5 px past occluding edges; see :meth:`window`).
        sigma_spatial: px (default ``radius``); sigma_color: intensity in [0, 1] (default 0.1: a window pixel
            half the range away from the centre weighs e^-12.5, so a dark backdrop beside a lit object does not
            borrow the object's texture).
        iterations: photometric iterations (default 4: fountain-P11 96.6 % within 1 % as with 5, in 4/5 of the
            time; benchmarks/RESULTS.md); geometric_iterations: with geometric consistency
            (default 1; 0 skips the pass).
        lam: weight of the reprojection error (default 0.3, COLMAP's); max_error: px cap (default 3).
        max_cost: pixels with a larger final cost become NaN (default 0.6, i.e. weighted NCC below 0.4).
        min_texture: pixels whose weighted window standard deviation (intensity in [0, 1]) is below this become
            NaN (default 0.015, 4 gray levels: a black backdrop's sensor noise matches anywhere).
        shifted_passes: shiftable-window passes at the end (default 0; 1 takes the synthetic box + sphere from
            94.4 to 95.5 % within 0.5 % but fountain-P11 from 96.75 to 96.60 % within 1 % in 1.23x the time,
            benchmarks/RESULTS.md); shift_diagonals: also shift along the diagonals (no better on the box);
            agree: a pixel takes part where a neighbour's plane predicts its depth more than this relative
            difference away (default 0.01; 0.002 moves more pixels for no gain, 0.02 fewer and loses some).
        window_pattern: "checker" (default) samples one colour of the window grid's checkerboard (corners and
            centre included: half the samples over the same extent), "full" all of it. trials: random
            refinements per pixel and iteration after the first ``full_trials`` (default 1) photometric
            iterations, which try 4 (a fresh plane, a perturbed depth, a perturbed normal, both): 4, or 2 (default:
            the fresh plane and both). Both defaults cut the work per view to about 0.4 for about half a point
            within 1 % on fountain-P11 (benchmarks/speed_mvs.py, RESULTS.md "Multi-view PatchMatch, 3x").
        converged: a neighbour's plane within this relative depth of the pixel's own (and 1 - cos of the normal
            angle) is not tried (default 1e-7: only the same plane).
        levels: image scales, coarse to fine (mvs/coarse_to_fine.py). Default (None): 3 when every view's shorter
            side is at least 512 px (fountain-P11 at half size), else 1 (one scale, the passes above). With 2 or
            more, the scene scaled by 2^-(levels-1) runs the passes above, and each finer level (twice the
            resolution) starts from the coarser planes and runs ``fine_iterations`` photometric iterations
            (default 1), then ``fine_geometric_iterations`` geometric ones (default 0) against the sources' maps
            of this level (or, without fine photometric iterations, the coarser level's, upsampled); the
            perturbation keeps halving from where the coarser level left it. On fountain-P11 at 768x512, 3 levels
            take 0.38 of the CPU time for 95.6 % within 1 % (96.3 % with 1; 2 levels: 0.49, 95.9 %;
            benchmarks/RESULTS.md, "coarse to fine").
        seed: random seed (default 0).
        memory_budget: bytes for the per-view arrays (default: the package's).
    """

    n_sources: int = 5
    best_k: int = 2
    radius: int | None = None
    step: int | None = None
    sigma_spatial: float | None = None
    sigma_color: float = 0.1
    iterations: int = 4
    geometric_iterations: int = 1
    lam: float = 0.3
    max_error: float = 3.0
    max_cost: float = 0.6
    min_texture: float = 0.015
    shifted_passes: int = 0
    shift_diagonals: bool = False
    agree: float = 0.01
    converged: float = 1e-7
    trials: int = 2
    full_trials: int = 1
    window_pattern: str = "checker"
    levels: int | None = None
    fine_iterations: int = 1
    fine_geometric_iterations: int = 0
    seed: int = 0
    memory_budget: int | None = None

    def window(self, size: tuple[int, int]) -> tuple[int, int]:
        """(radius, step) for a view of ``size`` (width, height): the given ones, or the defaults above."""
        radius = self.radius if self.radius is not None else int(np.clip(round(min(size) / 80), 2, 5))
        if self.step is not None:
            return radius, min(self.step, radius)
        return radius, 1 if radius <= 3 else 2

    def offsets(self, size: tuple[int, int]) -> np.ndarray:
        """The window's sample offsets (n, 2) int64 as (dy, dx) for a view of ``size``: the grid of
        :meth:`window`, all of it (``window_pattern`` "full") or the samples of one checkerboard colour, corners
        and centre included ("checker": half the samples over the same extent)."""
        radius, step = self.window(size)
        grid = np.arange(-radius, radius + 1, step)
        i, j = np.meshgrid(np.arange(len(grid)), np.arange(len(grid)), indexing="ij")
        keep = np.ones(i.shape, bool) if self.window_pattern == "full" else (i + j) % 2 == 0
        return np.ascontiguousarray(np.stack([grid[i[keep]], grid[j[keep]]], axis=1).astype(np.int64))

    def level_count(self, scene: Scene) -> int:
        """The levels of a run on ``scene``: ``levels``, or the default above."""
        if self.levels is not None:
            return self.levels
        return 3 if min(min(v.size) for v in scene.views) >= 512 else 1

    def passes(self, levels: int) -> int:
        """The passes over the views of a run with ``levels`` levels (each reports every view once to its
        ``progress``): photometric, geometric if any, at the coarsest level, the same with the fine iterations
        at each finer one."""
        fine = int(self.fine_iterations > 0) + int(self.fine_geometric_iterations > 0)
        return 1 + int(self.geometric_iterations > 0) + (levels - 1) * fine

    def check(self) -> None:
        if self.n_sources < 1 or not 1 <= self.best_k:
            raise InvalidInputError(f"n_sources and best_k must be >= 1, got {self.n_sources}, {self.best_k}")
        if (self.radius is not None and self.radius < 1) or (self.step is not None and self.step < 1) or (
                self.radius is not None and self.step is not None and self.step > self.radius):
            raise InvalidInputError(f"need radius >= step >= 1, got radius={self.radius}, step={self.step}")
        if self.iterations < 1 or self.geometric_iterations < 0 or self.shifted_passes < 0:
            raise InvalidInputError("iterations must be >= 1, geometric_iterations and shifted_passes >= 0")
        if self.trials not in (2, 4) or self.full_trials < 0:
            raise InvalidInputError(f"trials must be 2 or 4 and full_trials >= 0, got {self.trials}, {self.full_trials}")
        if self.window_pattern not in ("full", "checker"):
            raise InvalidInputError(f"window_pattern must be 'full' or 'checker', got {self.window_pattern!r}")
        fine = (self.fine_iterations, self.fine_geometric_iterations)
        if (self.levels is not None and self.levels < 1) or min(fine) < 0 or (self.levels != 1 and sum(fine) < 1):
            raise InvalidInputError(f"need levels >= 1 (or None), fine_iterations and fine_geometric_iterations "
                                    f">= 0, one of them >= 1 unless levels is 1; got levels={self.levels}, "
                                    f"fine_iterations={fine[0]}, fine_geometric_iterations={fine[1]}")
        if not self.agree >= 0:
            raise InvalidInputError(f"agree must be >= 0, got {self.agree}")


def estimate_bytes(scene: Scene, ref: int, n_sources: int, radius: int, step: int) -> int:
    """Bytes the PatchMatch of one view allocates: weights, state, the source images and depth maps."""
    w, h = scene.views[ref].size
    n_win = len(range(-radius, radius + 1, step)) ** 2
    # float32 weights and window statistics; float64 depth, normal, cost, photometric cost; int32 stamps; the
    # float32 results
    per_pixel = 4 * (n_win + 3) + 8 * (1 + 3 + 1 + 1) + 4 + 4 * 5
    src = sum(v.size[0] * v.size[1] for v in scene.views) / len(scene) * n_sources * 8
    return int(h * w * per_pixel + src)


class _Sources:
    """The arrays the kernels need about the source views of one reference view."""

    def __init__(self, scene: Scene, ref: int, sources: list[int], grays: dict, depths: dict | None):
        view = scene.views[ref]
        S = len(sources)
        wmax = max(scene.views[s].size[0] for s in sources)
        hmax = max(scene.views[s].size[1] for s in sources)
        self.srcs = np.zeros((S, hmax, wmax), np.float32)
        self.sizes = np.zeros((S, 2), np.int64)
        self.A = np.zeros((S, 3, 3)); self.b = np.zeros((S, 3))
        self.Rr = np.zeros((S, 3, 3)); self.tr = np.zeros((S, 3))
        self.Ks = np.zeros((S, 3, 3)); self.Ksi = np.zeros((S, 3, 3))
        self.depth = np.full((S, hmax, wmax) if depths else (S, 1, 1), np.nan, np.float32)
        Kri = np.linalg.inv(view.K)
        for j, s in enumerate(sources):
            v = scene.views[s]
            g = grays[s]
            self.srcs[j, :g.shape[0], :g.shape[1]] = g
            self.sizes[j] = v.size
            R, t = relative_pose(view, v)
            self.A[j] = v.K @ R @ Kri
            self.b[j] = v.K @ t
            self.Rr[j], self.tr[j], self.Ks[j], self.Ksi[j] = R, t, v.K, np.linalg.inv(v.K)
            if depths:
                d = depths[s]
                self.depth[j, :d.shape[0], :d.shape[1]] = d


def patchmatch_view(scene: Scene, ref: int, sources: list[int], params: PatchMatchParams = PatchMatchParams(),
                    depth_range=None, grays: dict | None = None, source_depths: dict | None = None,
                    init: DepthNormal | None = None, unfiltered: bool = False, level: int = 0) -> DepthNormal:
    """PatchMatch depth and normals for view ``ref`` against ``sources``.

    ``source_depths`` (view index -> depth map) switches on geometric consistency; ``init`` starts from an
    earlier result instead of random planes; ``grays`` caches the gray images (view index -> float32 in [0, 1];
    a dict that is filled in, or a mapping that loads on demand such as the workspace's).
    ``unfiltered``: keep every pixel's depth and normal (the cost is +inf where the texture is below
    ``min_texture``), for a later pass to start from; by default pixels over ``max_cost`` or under
    ``min_texture`` are NaN. ``level`` > 0: a finer level of ``params.levels`` (``init`` from the coarser one):
    ``fine_iterations`` photometric iterations instead of ``iterations``, the perturbation continuing the coarser
    levels' schedule.
    """
    from . import patchmatch_kernels as pmk
    from .patchmatch_cost import CostConfig, CostData, bilateral_weights

    params.check()
    if not sources:
        raise InvalidInputError(f"view {scene.views[ref].name} has no source views")
    budget = DEFAULT_MEMORY_BUDGET if params.memory_budget is None else params.memory_budget
    radius, step = params.window(scene.views[ref].size)
    need = estimate_bytes(scene, ref, len(sources), radius, step)
    if need > budget:
        w, h = scene.views[ref].size
        raise MemoryBudgetError(f"PatchMatch on {w}x{h} pixels with {len(sources)} source views needs about "
                                f"{format_bytes(need)}, over the {format_bytes(budget)} budget; downscale the scene "
                                f"(--scale {max(0.1, (budget / need) ** 0.5):.2f}) or use fewer views (--views)")
    near, far = check_depth_range(depth_range) if depth_range is not None else scene.depth_range_of(ref)
    grays = grays if grays is not None else {}
    for i in [ref, *sources]:
        if i not in grays:
            grays[i] = gray_image(scene.views[i].image())
    view = scene.views[ref]
    ref_img = grays[ref]
    h, w = ref_img.shape
    geo = source_depths is not None
    src = _Sources(scene, ref, sources, grays, source_depths)
    window = params.offsets(view.size)
    weights = np.empty((h, w, len(window)), np.float32)
    wsum, mean, std = (np.empty((h, w), np.float32) for _ in range(3))
    bilateral_weights(ref_img, window, float(params.sigma_spatial or radius), params.sigma_color, weights, wsum,
                      mean, std)
    data = CostData(ref=ref_img, window=window, weights=weights, wsum=wsum, mean=mean, std=std, Kr=view.K.copy(),
                    Kri=np.linalg.inv(view.K), A=src.A, b=src.b, srcs=src.srcs, sizes=src.sizes,
                    src_depth=src.depth, Rr=src.Rr, tr=src.tr, Ks=src.Ks, Ksi=src.Ksi)
    config = CostConfig(radius=radius, best_k=min(params.best_k, len(sources)), geo=geo,
                        lam=float(params.lam), max_err=float(params.max_error))
    inv_near, inv_far = 1.0 / near, 1.0 / far
    if init is None:
        depth = np.empty((h, w), np.float64)
        normal = np.empty((h, w, 3), np.float64)
        pmk.initialise(params.seed, inv_near, inv_far, data.Kri, depth, normal)
    else:
        depth = np.where(np.isfinite(init.depth), init.depth, np.sqrt(near * far)).astype(np.float64)
        normal = np.where(np.isfinite(init.normal), init.normal, np.array([0.0, 0.0, -1.0])).astype(np.float64)
    cost = np.empty((h, w), np.float64)
    photo = np.full((h, w), np.inf)  # with geometric consistency: the photometric cost of each pixel's plane
    pmk.initial_costs(depth, normal, cost, photo, data, config)
    changed = np.full((h, w), pmk.UNCHANGED, np.int32)
    evals = np.zeros(h, np.int64)
    photo_iter = params.iterations if level == 0 else params.fine_iterations
    n_iter = (params.geometric_iterations if level == 0 else params.fine_geometric_iterations) if geo else photo_iter
    # iterations run before this pass, at this level and the coarser ones
    before = (photo_iter if geo else 0) + (params.iterations + params.geometric_iterations + (level - 1) * (
        params.fine_iterations + params.fine_geometric_iterations) if level else 0)
    for it in range(n_iter):
        settings = pmk.PassConfig(seed=params.seed, inv_near=inv_near, inv_far=inv_far,
                                  iteration=it + (100 if geo else 0) + 1000 * level,
                                  perturb=0.5 ** (it + before + 1),
                                  converged=float(params.converged),
                                  trials=4 if it < params.full_trials and not geo and not level else params.trials)
        for colour in (0, 1):
            pmk.red_black_pass(colour, 2 * it + colour, depth, normal, cost, photo, changed, evals, data, config,
                               settings, OFFSETS)
    shifts = _shifts(radius, params.shift_diagonals)
    moved = np.zeros((h, w), np.uint8)
    if not unfiltered:  # the last pass: a later one starts from these planes
        for _ in range(params.shifted_passes):
            pmk.shifted_window_pass(depth.copy(), normal.copy(), depth, normal, cost, moved, shifts, params.agree,
                                    data, config, OFFSETS)
    if moved.any():  # judge the result photometrically
        pmk.final_costs(depth, normal, cost, moved, shifts, data, config._replace(geo=False))
    elif geo:  # the red-black passes kept the photometric cost of every plane
        cost = photo
    cost[std < params.min_texture] = np.inf
    depth = depth.astype(np.float32)
    normal = normal.astype(np.float32)
    if not unfiltered:
        bad = ~(cost <= params.max_cost)
        depth[bad] = np.nan
        normal[bad] = np.nan
    return DepthNormal(depth, normal, cost.astype(np.float32), list(sources))


def _shifts(radius: int, diagonals: bool) -> np.ndarray:
    axes = [[0, 0], [-radius, 0], [radius, 0], [0, -radius], [0, radius]]
    diag = [[-radius, -radius], [-radius, radius], [radius, -radius], [radius, radius]] if diagonals else []
    return np.array(axes + diag, np.int64)


def patchmatch_scene(scene: Scene, params: PatchMatchParams = PatchMatchParams(), views: list[int] | None = None,
                     depth_range=None, progress: Callable[[str, int], None] | None = None) -> dict[int, DepthNormal]:
    """PatchMatch every view of ``scene`` (or ``views``): the photometric pass for all, then the geometric pass
    (when ``params.geometric_iterations`` > 0) against the first pass's depth maps. ``progress(stage, index)`` is
    called after each view. Every result is kept in memory; :func:`patchmatch_into` writes them to a workspace
    instead."""
    from .workspace import FINAL, MemoryStore

    store = MemoryStore(scene)
    views = list(range(len(scene))) if views is None else list(views)
    patchmatch_into(store, params, views, depth_range, progress)
    return {i: store.load(FINAL, i) for i in views}


def patchmatch_into(store, params: PatchMatchParams = PatchMatchParams(), views: list[int] | None = None,
                    depth_range=None, progress: Callable[[str, int], None] | None = None, run_pass=None) -> None:
    """:func:`patchmatch_scene` into ``store`` (a :class:`~stereodepth.mvs.workspace.Workspace` or
    :class:`~stereodepth.mvs.workspace.MemoryStore`): each view's maps are saved as soon as it is done, views the
    store already holds are skipped (a resumed run), and the other views' first-pass maps are read back from the
    store when the geometric pass needs them, so only the store's cache holds more than one view. ``run_pass``
    runs one pass's views (default :func:`~stereodepth.mvs.distributed.run_local`, in order, in this process;
    :class:`~stereodepth.mvs.distributed.DaskViews` sends them to Dask workers). With ``params.levels`` > 1 the
    coarser levels run first, here and in memory (their maps are small), for the views still to finish and
    their sources; their passes are reported as "coarse photometric" and "coarse geometric"."""
    from .coarse_to_fine import coarser_maps, run_level
    from .distributed import run_local
    from .view_selection import select_source_views
    from .workspace import FINAL

    params.check()
    scene = store.scene
    views = list(range(len(scene))) if views is None else list(views)
    sources = {i: select_source_views(scene, i, params.n_sources) for i in views}
    ranges = {i: (check_depth_range(depth_range) if depth_range is not None else scene.depth_range_of(i))
              for i in views}
    todo = [i for i in views if not store.done(FINAL, i)]
    top = params.level_count(scene) - 1
    steps = (photometric_step, geometric_step)
    prior = coarser_maps(scene, params, top, views, sources, ranges, todo, progress, steps) if top and todo else None
    run_level(store, params, top, top, views, todo, sources, ranges, prior, progress, run_pass or run_local, False,
              steps)
    store.finish()


def _upsampled(store, prior, i: int) -> DepthNormal:
    from .coarse_to_fine import upsample_planes

    coarse, maps = prior
    return upsample_planes(coarse.views[i], store.scene.views[i], maps[i])


def photometric_step(params: PatchMatchParams, sources: dict, ranges: dict, geometric: bool, store, i: int, *,
                     level: int = 0, prior=None, unfiltered: bool = False) -> None:
    """View ``i``'s first pass into ``store``; before a geometric pass, every pixel keeps its plane (unfiltered):
    the pass starts from it (COLMAP does the same). ``prior`` (a coarser level's scene and maps) gives the
    starting planes; ``unfiltered`` keeps every plane in the final maps too (a coarser level's)."""
    from .workspace import FINAL, FIRST

    init = _upsampled(store, prior, i) if prior is not None else None
    res = patchmatch_view(store.scene, i, sources[i], params, ranges[i], store.grays(), init=init,
                          unfiltered=geometric or unfiltered, level=level)
    store.save(FIRST if geometric else FINAL, i, res)


def geometric_step(params: PatchMatchParams, sources: dict, ranges: dict, store, i: int, *, level: int = 0,
                   prior=None, unfiltered: bool = False) -> None:
    """View ``i``'s geometric pass into ``store``, against its sources' filtered first-pass depths (a source
    outside the run's views has none); with ``prior`` (a coarser level's scene and maps, upsampled) instead of
    this level's first pass."""
    from .workspace import FINAL, FIRST

    scene = store.scene

    def first(s: int) -> DepthNormal:
        return store.load(FIRST, s) if prior is None else _upsampled(store, prior, s)

    def filtered(s: int) -> np.ndarray:
        if s not in sources:
            return np.full(scene.views[s].size[::-1], np.nan, np.float32)
        r = first(s)
        return np.where(r.cost <= params.max_cost, r.depth, np.nan).astype(np.float32)

    src_depths = {s: filtered(s) for s in sources[i]}
    store.save(FINAL, i, patchmatch_view(scene, i, sources[i], params, ranges[i], store.grays(), src_depths,
                                         init=first(i), unfiltered=unfiltered, level=level))
