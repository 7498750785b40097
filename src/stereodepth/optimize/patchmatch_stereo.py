"""PatchMatch Stereo with slanted support planes (Bleyer, Rhemann & Rother, "PatchMatch Stereo - Stereo Matching
with Slanted Support Windows", BMVC 2011, doi:10.5244/C.25.14).

Every pixel p of each view carries a plane f_p in disparity space, d = a x + b y + c, and its cost

    m(p, f) = sum_{q in W_p} w(p, q) rho(q, q - s (a q_x + b q_y + c)),      w(p, q) = exp(-||I_p - I_q||_1 / gamma),
    rho(q, q') = (1 - alpha) min(||I_q - I'_q'||_1, tau_col) + alpha min(|dI/dx_q - dI'/dx_q'|, tau_grad),

where s = +1 for the left (reference) view and -1 for the right one, I' is the other view sampled linearly at the
sub-pixel match q', and W_p a square window (every ``stride``-th pixel of radius ``radius``). Planes start random
(a disparity uniform in the range and a random unit normal), then each iteration improves them by

* spatial propagation: four directional sweeps (left to right, top to bottom, then back; the order flips every
  iteration, as the paper's scan order does), each pixel trying its predecessor's plane; rows (columns) are
  independent within a sweep, so they run in parallel and a good plane still crosses the whole image in one sweep;
* view propagation: the plane of the pixel that p's current disparity points to in the other view is tried,
  converted to this view (d = a x_r + b y + c in the right view is d = (a x_l + b y + c) / (1 + a) in the left);
* plane refinement: random changes of the disparity at p (within +-dz) and of the normal (within +-dn), halving
  both from (d_max - d_min) / 2 and 1 until dz < 0.1.

Work skipped without changing the result: a sweep does not try a neighbour's plane again when that plane has not
changed since the pixel last tried it (the pixel's cost has only fallen since), and a plane stops being summed once
its partial cost reaches the best so far. Work skipped at some cost in accuracy, both off by default:
``refine_decay`` < 1 starts later iterations' refinement at smaller perturbations, and ``coarse_iterations`` sums
the initialisation's and the first iterations' costs over a quarter of the window samples. The kernels (typed
parameters, the cost's row loop) are in :mod:`stereodepth.optimize.patchmatch_kernels`.

Coarse to fine (``levels`` > 1; the schedule of Xu & Tao's ACMM, CVPR 2019, which multi-view PatchMatch runs): the
pair is halved ``levels`` - 1 times (:mod:`stereodepth.optimize.patchmatch_pyramid`); the coarsest level runs the
whole schedule above from random planes, with the disparity range, ``radius`` and ``stride`` divided by its scale;
each finer level starts from the planes of the level below carried up (same slopes, d_f = a x_f + b y_f + 2 c -
(a + b) / 2 at pixel centres on integer coordinates), scores them and runs ``fine_iterations`` iterations whose
refinement starts at ``fine_refine`` times the paper's first perturbation (or, with ``fine_dz`` > 0, at ``fine_dz``
px of that level's disparity; the normal's step still from ``fine_refine``) and halves down to ``fine_min_dz``.
The full-size level may sample its window more sparsely (``full_stride``: every ``full_stride``-th pixel, the
radius rounded to a multiple of it; the coarser levels' windows derived from ``radius`` and ``stride`` as before),
and the finer levels may sum every ``fine_subsample``-th row and column of their sample grid (the full-size level
holds most of the pixels). All these are off by default: on MiddEval3-Q and the unseen Middlebury 2001/2003 scenes
they cost accuracy (benchmarks/RESULTS.md). ``levels=1`` (default) is the single-scale schedule, bit for bit.

Planes steeper than ``max_slope`` (px of disparity per px) are not considered: with |a| near 1 a window maps onto
a single column of the other view and matches anything (a degenerate plane the paper's random normals produce).
Random numbers come from a counter-based hash of (seed, pixel, iteration, draw), and no pixel reads a plane that
another thread is writing: the output is the same bit for bit, run after run, whatever the number of threads.

Cost. ``ad_weight`` scales the paper's rho; ``census_weight`` adds beta * Hamming(census_q, census_q') per window
pixel (9 x 7 census of the gray images, linearly interpolated between the two columns around q'). The default
(ad_weight 1, census_weight 0.1) recovers slanted planes to a few hundredths of a pixel on exact synthetic pairs;
the ``slanted`` preset uses census alone (ad_weight 0, census_weight 1), which measured better on MiddEval3-Q,
whose views differ in exposure and lighting (benchmarks/RESULTS.md).

``cost="ncc"`` replaces m(p, f) by multi-view PatchMatch's cost for one source (Schönberger et al., ECCV 2016):
1 - the NCC of the gray views (channel mean, on [0, 1]) over the window samples, with bilateral weights
exp(-|q - p|² / (2 radius²) - (I_q - I_p)² / (2 · 0.1²)), the other view sampled at the plane's rectified
homography (:mod:`stereodepth.cost.plane_window`, the code multi-view PatchMatch runs); the schedule (sweeps,
view propagation, refinement) is this module's. NCC ignores a gain and offset between the views.

Post-processing is refinement (:func:`stereodepth.refine.patchmatch_refinement.refine_patchmatch`; the whole
method with it: :func:`stereodepth.refine.patchmatch_refinement.patchmatch_stereo`): a left-right check, then with
``dense=True`` the plane-based fill and the weighted median of the filled pixels (:mod:`stereodepth.refine.plane_fill`);
with ``segment_scale`` the failures inside well-fitted colour segments take their segment's plane first
(:mod:`stereodepth.refine.segment_planes`); a ``fallback`` disparity's values come before both fills. The ``slanted``
preset uses both (``fallback_preset = "accurate"``: the pipeline computes that preset's census + gradient SGM
disparity, checked, and passes it on; then segments of scale 60): where PatchMatch's planes fail the check, its
matching cost was misleading, and the choice among candidate planes by that same cost measured worse than any fill
(benchmarks/RESULTS.md).

Interface. PatchMatch does not search a cost volume (its disparities are continuous and its planes are tested on
the fly), so it takes the pair, not an (H, W, D) volume: :func:`patchmatch_planes` returns the planes and costs
of both views. In the pipeline it is the optimizer ``patchmatch`` (:func:`patchmatch_optimizer`, called with
``volume=None`` and the prepared pair; preset ``slanted``).

Memory: per view the image (float32, C channels), its gradient, census codes (uint64), the support distances (one
byte per window sample S), a plane (3 float64), a cost (float32) and the skip bookkeeping (5 int32) per pixel: about
H W (2 (4 C + 8 + S) + 2 * 48) bytes, no volume; with the census alone also a uint8 table of census distances per
view (one byte per column the window can match, about the disparity range + 4 max_slope radius), where it fits in
what the budget leaves.

The paper's parameters (window 35 x 35, gamma = 10, alpha = 0.9, tau_col = 10, tau_grad = 2, 3 iterations) are for
images of about 450 x 375; the defaults here keep the colour terms and use a smaller, strided window for speed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from ..cost.census import census_transform
from ..cost.plane_window import bilateral_weights
from ..cost.volume import DEFAULT_MEMORY_BUDGET, check_budget
from ..errors import InvalidInputError
from ..images import to_float, to_gray, validate_disparity_range, validate_pair
from . import patchmatch_kernels as kernels
from .patchmatch_pyramid import halve_image, level_window, upsample_planes

@dataclass
class PatchMatchPlanes:
    """Planes d = a x + b y + c of both views (each (H, W, 3) float64, in that view's pixel coordinates) and their
    costs m(p, f_p) ((H, W) float32)."""

    left: np.ndarray
    right: np.ndarray
    cost_left: np.ndarray
    cost_right: np.ndarray

    def disparity(self, view: str = "left") -> np.ndarray:
        """The disparity a x + b y + c of each pixel, float32 (H, W)."""
        planes = self.left if view == "left" else self.right
        return plane_disparity(planes)


def plane_disparity(planes: np.ndarray) -> np.ndarray:
    """float32 (H, W) disparity a x + b y + c of (H, W, 3) planes."""
    h, w = planes.shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    return (planes[:, :, 0] * x + planes[:, :, 1] * y + planes[:, :, 2]).astype(np.float32)


def _gradient_x(image: np.ndarray) -> np.ndarray:
    gray = to_gray(image, weights="mean")
    g = np.zeros_like(gray, dtype=np.float32)
    g[:, 1:-1] = 0.5 * (gray[:, 2:] - gray[:, :-2])
    return np.ascontiguousarray(g)


def float_channels(image: np.ndarray) -> np.ndarray:
    """The image as float32 (H, W, C), a gray one with C = 1: the layout the kernels (and the weighted median) read."""
    f = to_float(image)
    return np.ascontiguousarray(f[:, :, None] if f.ndim == 2 else f)


def weight_table(gamma: float) -> np.ndarray:
    """float32 exp(-k / gamma) for the support distances k = 0 .. 255 (see :func:`kernels.support_distances`)."""
    return np.exp(-np.arange(256, dtype=np.float64) / float(gamma)).astype(np.float32)


#: the costs of :func:`patchmatch_planes`: Bleyer et al.'s adaptive-support rho (+ census), or 1 - weighted NCC
PLANE_COSTS = ("support", "ncc")
#: the coarsest pyramid level keeps at least this many pixels on its shorter side (``levels`` is capped)
MIN_LEVEL_SIDE = 16
#: the NCC cost's colour scale of the bilateral weights (gray on [0, 1]; multi-view PatchMatch's default)
NCC_SIGMA_COLOR = 0.1


def _check_params(radius, stride, iterations, gamma, alpha, tau_colour, tau_gradient, max_slope, ad_weight,
                  census_weight, refine_decay, coarse_iterations, cost="support", levels=1, fine_iterations=1,
                  fine_refine=0.25, fine_dz=0.0, fine_min_dz=0.1, fine_subsample=1, full_stride=None):
    if cost not in PLANE_COSTS:
        raise InvalidInputError(f"patchmatch cost must be one of {', '.join(PLANE_COSTS)}, got {cost!r}")
    for name, v in (("radius", radius), ("stride", stride), ("iterations", iterations),
                    ("fine_subsample", fine_subsample),
                    ("coarse_iterations", coarse_iterations), ("levels", levels), ("fine_iterations", fine_iterations)):
        low = 0 if name in ("iterations", "coarse_iterations", "fine_iterations") else 1
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
            raise InvalidInputError(f"patchmatch {name} must be an integer >= {low}, got {v!r}")
    for name, v in (("gamma", gamma), ("tau_colour", tau_colour), ("tau_gradient", tau_gradient)):
        if not np.isfinite(v) or v <= 0:
            raise InvalidInputError(f"patchmatch {name} must be > 0, got {v!r}")
    if not 0 <= alpha <= 1:
        raise InvalidInputError(f"patchmatch alpha must be in [0, 1], got {alpha!r}")
    if not max_slope > 0:
        raise InvalidInputError(f"patchmatch max_slope must be > 0 (px of disparity per px), got {max_slope!r}")
    if not 0 < refine_decay <= 1:
        raise InvalidInputError(f"patchmatch refine_decay must be in (0, 1], got {refine_decay!r}")
    if not 0 < fine_refine <= 1:
        raise InvalidInputError(f"patchmatch fine_refine must be in (0, 1], got {fine_refine!r}")
    if not (np.isfinite(fine_dz) and fine_dz >= 0):
        raise InvalidInputError(f"patchmatch fine_dz must be >= 0 (px; 0: fine_refine's fraction), got {fine_dz!r}")
    if not (np.isfinite(fine_min_dz) and fine_min_dz > 0):
        raise InvalidInputError(f"patchmatch fine_min_dz must be > 0 (px), got {fine_min_dz!r}")
    if full_stride is not None and (isinstance(full_stride, bool) or not isinstance(full_stride, (int, np.integer))
                                    or full_stride < 1):
        raise InvalidInputError(f"patchmatch full_stride must be None or an integer >= 1, got {full_stride!r}")
    if not (ad_weight >= 0 and census_weight >= 0 and ad_weight + census_weight > 0):
        raise InvalidInputError(f"patchmatch ad_weight and census_weight must be >= 0 and not both 0, got "
                                f"{ad_weight!r} and {census_weight!r}")


def patchmatch_planes(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0, *,
                      radius: int = 10, stride: int = 2, iterations: int = 2, gamma: float = 10.0,
                      alpha: float = 0.9, tau_colour: float = 10.0, tau_gradient: float = 2.0,
                      max_slope: float = 0.6, ad_weight: float = 1.0, census_weight: float = 0.1,
                      census_window: tuple[int, int] = (9, 7), refine_decay: float = 1.0,
                      coarse_iterations: int = 0, levels: int = 1, fine_iterations: int = 1,
                      fine_refine: float = 0.25, fine_dz: float = 0.0, fine_min_dz: float = 0.1,
                      fine_subsample: int = 1, full_stride: int | None = None, seed: int = 0, cost: str = "support",
                      memory_budget: int | None = None,
                      progress: Callable[[int, int], None] | None = None) -> PatchMatchPlanes:
    """Slanted planes of both views of a rectified pair by PatchMatch Stereo (see the module docstring).

    Args:
        left, right: the rectified pair (gray or colour, any dtype; see :mod:`stereodepth.images`).
        max_disparity, min_disparity: the disparity range (px); every plane keeps its own pixel's disparity in it.
        radius: half-size of the support window (px); default 10 (a 21 x 21 window).
        stride: sample every ``stride``-th pixel of the window in x and y (1 = all); default 2.
        iterations: PatchMatch iterations (each: both views, four sweeps and a refinement pass); default 2.
        gamma: colour scale of the adaptive support weights (8-bit L1 units); default 10.
        alpha: weight of the gradient term against the colour term; default 0.9.
        tau_colour, tau_gradient: truncations of the colour (L1 over channels) and gradient differences; 10 and 2.
        refine_decay: iteration i's refinement starts at ``refine_decay ** i`` times the paper's first
            perturbation ((d_max - d_min) / 2 in disparity, 1 in the normal): 1 (default) is the paper's; below 1
            later iterations skip the coarse draws that rarely win once the planes have converged.
        coarse_iterations: the random initialisation and this many first iterations sum the cost over every
            second row and column of the window's sample grid (about a quarter of the samples); the later
            iterations, over all of it. Default 0 (the whole window throughout).
        levels: pyramid levels (1, default: the single-scale schedule; see the module docstring); capped so that
            the coarsest level keeps :data:`MIN_LEVEL_SIDE` pixels on its shorter side.
        fine_iterations: iterations at each level above the coarsest (default 1).
        fine_refine: those levels' refinement starts at this fraction of the paper's first perturbation (the
            planes carried up are already close); default 0.25.
        fine_dz: > 0: those levels' first disparity perturbation in px of the level (the normal's from
            ``fine_refine``); default 0 (``fine_refine``'s fraction of the range).
        fine_min_dz: those levels' refinement stops below this disparity perturbation (px); default 0.1.
        fine_subsample: those levels sum the cost over every ``fine_subsample``-th row and column of the window's
            sample grid; default 1 (all of it).
        full_stride: the window stride at full size when ``levels`` > 1 (default None: ``stride``), its radius
            the multiple of it nearest ``radius`` (14 and 3: radius 15, 11 x 11 samples); the coarser levels'
            windows follow from ``radius`` and ``stride`` (:func:`~.patchmatch_pyramid.level_window`).
        seed: seed of the random initialisation and refinement.
        cost: "support" (default): m(p, f) of the module docstring; "ncc": 1 - bilateral-weighted NCC of the gray
            views, multi-view PatchMatch's cost for one source (gamma, alpha, the tau, ad/census weights unused).
        memory_budget: bytes (default: the package's budget).
        progress: called as ``progress(done, total)`` after each pass over a view (``total = 2 (1 + iterations)
            + 2 (1 + fine_iterations) (levels - 1)``).
    """
    validate_pair(left, right)
    max_disparity, min_disparity = validate_disparity_range(max_disparity, min_disparity, left.shape[1])
    _check_params(radius, stride, iterations, gamma, alpha, tau_colour, tau_gradient, max_slope, ad_weight,
                  census_weight, refine_decay, coarse_iterations, cost, levels, fine_iterations, fine_refine,
                  fine_dz, fine_min_dz, fine_subsample, full_stride)
    h, w = left.shape[:2]
    while levels > 1 and min(h, w) < 2 ** (levels - 1) * MIN_LEVEL_SIDE:
        levels -= 1  # a small pair runs fewer levels
    n_ch = 1 if left.ndim == 2 else min(left.shape[2], 3)
    r0, s0 = _full_window(radius, stride, full_stride if levels > 1 else None)
    samples = ((2 * r0) // s0 + 1) ** 2
    # per view: image, then gradient, census codes and support distances, or gray, weights and their statistics
    per_view = 4 * n_ch + (8 + samples if cost == "support" else 16 + 4 * samples)
    per_pixel = 2 * per_view + 2 * 48
    need = check_budget(h, w, 1, per_pixel, 1.0, memory_budget, "PatchMatch planes and images")
    opts = dict(gamma=gamma, alpha=alpha, tau_colour=tau_colour, tau_gradient=tau_gradient, max_slope=max_slope,
                ad_weight=ad_weight, census_weight=census_weight, census_window=census_window,
                refine_decay=refine_decay, seed=seed, cost=cost,
                table_budget=(DEFAULT_MEMORY_BUDGET if memory_budget is None else memory_budget) - need)
    total = 2 * (1 + iterations) + 2 * (1 + fine_iterations) * (levels - 1)
    counter = _Progress(progress, total)
    if levels == 1:
        return _level(left, right, float(min_disparity), float(max_disparity), None, radius, stride, iterations,
                      coarse_iterations, None, counter, **opts)
    # coarse to fine: the full schedule at the coarsest level, then each finer level from the planes carried up
    pyramid = [(left, right)]
    for _ in range(levels - 1):
        pyramid.append(tuple(halve_image(to_float(im)) for im in pyramid[-1]))
    result = None
    for level in range(levels - 1, -1, -1):
        f = 2.0 ** level
        lo, hi = min_disparity / f, max_disparity / f
        r, st = level_window(radius, stride, level)
        if level == 0:
            r, st = _full_window(radius, stride, full_stride)
        im_l, im_r = pyramid[level]
        start = None
        if result is not None:
            shape = im_l.shape[:2]
            start = (upsample_planes(result.left, shape, lo, hi), upsample_planes(result.right, shape, lo, hi))
        top = level == levels - 1
        fine = None if top else _Fine(fine_refine, fine_dz, fine_min_dz, fine_subsample)
        result = _level(im_l, im_r, lo, hi, start, r, st, iterations if top else fine_iterations,
                        coarse_iterations if top else 0, fine, counter, **opts)
    return result


def _full_window(radius, stride, full_stride):
    # (radius, stride) at full size: with full_stride, a symmetric window whose radius is a multiple of it
    if full_stride is None:
        return radius, stride
    return max(1, int(round(radius / full_stride))) * full_stride, full_stride


class _Progress:
    """Counts the passes over a view across the levels for ``progress(done, total)``."""

    def __init__(self, progress, total):
        self.progress, self.total, self.done = progress, total, 0

    def __call__(self):
        self.done += 1
        if self.progress is not None:
            self.progress(self.done, self.total)


class _Fine(NamedTuple):
    """The schedule of a level above the coarsest (see :func:`patchmatch_planes`'s ``fine_*`` arguments)."""

    refine: float
    dz: float
    min_dz: float
    subsample: int


_COARSEST = _Fine(1.0, 0.0, 0.1, 1)  # the single-scale schedule's refinement


def _level(left, right, d_lo, d_hi, start, radius, stride, iterations, coarse_iterations, fine, counter, *,
           gamma, alpha, tau_colour, tau_gradient, max_slope, ad_weight, census_weight, census_window,
           refine_decay, seed, cost, table_budget) -> PatchMatchPlanes:
    # one level's PatchMatch: random planes (start None) or the given (left, right) planes scored, then iterations
    # (fine: a finer level's schedule, None at the coarsest level)
    refine_scale, refine_dz, min_dz, fine_sub = _COARSEST if fine is None else fine
    h, w = left.shape[:2]
    views = plane_views(left, right, radius, stride, cost, census_weight if cost == "support" else 0.0,
                        census_window)
    lut = weight_table(gamma)
    prm = kernels.KernelParams(float(d_lo), float(d_hi), float(max_slope), int(radius), int(stride),
                               float(alpha), float(tau_colour), float(tau_gradient), float(ad_weight),
                               float(census_weight), int(seed) & 0x7FFFFFFF, 0.1, 1.0,
                               2 if coarse_iterations > 0 else fine_sub, cost == "ncc")
    views = kernels.with_hamming(views, prm, table_budget)
    if start is None:
        planes = [np.empty((h, w, 3), np.float64) for _ in range(2)]
    else:
        planes = [np.ascontiguousarray(p, dtype=np.float64) for p in start]
    costs = [np.empty((h, w), np.float32) for _ in range(2)]
    scored = [prm.subsample] * 2  # the window grid each view's costs were summed over
    changed = [np.zeros((h, w), np.int32) for _ in range(2)]  # the pass that last changed each plane
    tested = [np.full((h, w, 4), -1, np.int32) for _ in range(2)]  # ... that last tried each neighbour's plane
    pass_id = 0
    for v in range(2):
        if start is None:
            kernels.init_planes(planes[v], costs[v], views[v], views[1 - v], prm, lut)
        else:
            kernels.score_planes(planes[v], costs[v], views[v], views[1 - v], prm, lut)
        counter()
    for it in range(iterations):
        back = it % 2 == 1  # the paper alternates the scan order
        step = prm._replace(refine_start=float(refine_scale) * float(refine_decay) ** it,
                            subsample=2 if it < coarse_iterations else fine_sub,
                            refine_dz=float(refine_dz) * float(refine_decay) ** it, min_dz=float(min_dz))
        for v in range(2):
            if step.subsample != scored[v]:  # from the coarse grid to the whole window: costs summed again
                kernels.score_planes(planes[v], costs[v], views[v], views[1 - v], step, lut)
                scored[v] = step.subsample
                tested[v][:] = -1  # a plane that lost on the coarse grid may win on the whole window
            for along_rows, reverse in ((True, back), (False, back), (True, not back), (False, not back)):
                pass_id += 1
                kernels.sweep(planes[v], costs[v], views[v], views[1 - v], step, lut, along_rows, reverse,
                              changed[v], tested[v], pass_id)
            pass_id += 1
            kernels.refine_planes(planes[v], costs[v], planes[1 - v], views[v], views[1 - v], step, lut, it,
                                  changed[v], pass_id)
            counter()
    return PatchMatchPlanes(planes[0], planes[1], costs[0], costs[1])


def plane_views(left: np.ndarray, right: np.ndarray, radius: int, stride: int, cost: str = "support",
                census_weight: float = 0.1, census_window: tuple[int, int] = (9, 7)) -> list:
    """Both views' :class:`~stereodepth.optimize.patchmatch_kernels.ViewArrays` for :func:`patchmatch_planes`:
    with ``cost="support"`` the colour image, its x gradient, census codes (if ``census_weight`` > 0) and support
    distances; with ``cost="ncc"`` the gray view on [0, 1] and its bilateral weights over the window."""
    h, w = left.shape[:2]
    images = [float_channels(left), float_channels(right)]
    if cost == "ncc":
        grid = np.arange(-radius, radius + 1, stride)
        window = np.ascontiguousarray(np.stack(np.meshgrid(grid, grid, indexing="ij"), -1).reshape(-1, 2),
                                      dtype=np.int64)
        views = []
        for v in range(2):
            gray = to_gray(images[v], weights="mean", unit=True)
            weights = np.empty((h, w, len(window)), np.float32)
            wsum, mean, std = (np.empty((h, w), np.float32) for _ in range(3))
            bilateral_weights(gray, window, float(radius), NCC_SIGMA_COLOR, weights, wsum, mean, std)
            none = np.zeros((0, 0), np.float32)
            views.append(kernels.ViewArrays(images[v], none, np.zeros((0, 0), np.uint64),
                                            np.zeros((0, 0, 0), np.uint8), (1.0, -1.0)[v], v, gray, window,
                                            weights, wsum, mean, std))
        return views
    if census_weight > 0:
        codes = [census_transform(to_gray(to_float(im)), tuple(census_window)) for im in (left, right)]
    else:
        codes = [np.zeros((h, w), np.uint64)] * 2
    return [kernels.ViewArrays(images[v], _gradient_x(images[v]), codes[v],
                               kernels.support_distances(images[v], radius, stride), (1.0, -1.0)[v], v)
            for v in range(2)]


def patchmatch_optimizer(volume, left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0,
                         **params) -> PatchMatchPlanes:
    """The registered optimizer ``patchmatch`` (preset ``slanted``): :func:`patchmatch_planes` under the optimizer
    stage's calling convention. PatchMatch searches no volume, so :meth:`stereodepth.Pipeline.run` passes
    ``volume=None`` and the prepared pair (this function's ``takes_pair`` attribute tells it to), then hands the
    planes to :func:`stereodepth.refine.patchmatch_refinement.refine_patchmatch` with the stage's
    :data:`REFINEMENT_PARAMS`."""
    if volume is not None:
        raise InvalidInputError("the patchmatch optimizer works on the pair, not on a cost volume; pass volume=None")
    return patchmatch_planes(left, right, max_disparity, min_disparity, **params)


patchmatch_optimizer.takes_pair = True

#: Parameters of the ``patchmatch`` optimizer stage that belong to its post-processing
#: (:func:`stereodepth.refine.patchmatch_refinement.refine_patchmatch`), not to :func:`patchmatch_planes`;
#: ``fallback_preset`` names the preset whose checked disparity the pipeline computes for the failures.
REFINEMENT_PARAMS = ("left_right_max_diff", "median_radius", "segment_scale", "fallback_preset")
