"""Voxel colouring (Seitz & Dyer, "Photorealistic scene reconstruction by voxel coloring", IJCV 35(2), 1999,
doi:10.1023/A:1008176507526) and space carving (Kutulakos & Seitz, "A theory of shape by space carving", IJCV 38(3),
2000, doi:10.1023/A:1008191222954).

A box of the world is cut into cubic voxels. Voxels are visited in layers (slices of the grid, planes of constant x,
y or z) of increasing distance from the cameras, so that anything that can hide a voxel from a camera lies in an
earlier layer. For each voxel still occupied, each camera contributes the mean colour of the pixels of its
footprint (the square of side f s / z around the projected centre, s the voxel size) that no earlier coloured
voxel has claimed. With n >= ``min_views`` such views the voxel is photo-consistent when

    sigma = sqrt( (1/3) sum_channels Var_views(colour) ) <= threshold       (8-bit units),

it is then kept, coloured by the mean, and its footprint pixels are claimed in those cameras once the whole layer
is done (voxels of one layer cannot hide each other); otherwise it is carved. Voxels seen by fewer views are kept
uncoloured.

* :func:`voxel_colouring` makes one sweep with every camera, which is only valid when all cameras lie on the near
  side of the box along the sweep axis (the ordinal visibility constraint); it raises otherwise.
* :func:`space_carving` (the multi-sweep algorithm of Kutulakos & Seitz, section 6) sweeps a plane along +-x, +-y,
  +-z; while the plane is at coordinate p (moving in direction +e), only the cameras behind it (centre . e < p)
  take part, for which the layer order is a visibility order. Sweeps repeat until a round carves nothing. Cameras
  in a ring around the object, which voxel colouring excludes, are handled this way.

``background``: with a known background colour (the Middlebury rings are shot on black) a voxel whose centre
projects onto a background pixel (every channel <= ``background``) of any view lies outside that view's
silhouette and is carved before colouring (the visual hull), and background pixels in a footprint (seen past the
rim of the object) are no evidence for the voxel's colour and are skipped.

Output: :class:`VoxelModel`, whose :meth:`VoxelModel.points` are the coloured voxels' centres with their colours,
written by :func:`stereodepth.io.ply.write_ply`.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..cost.volume import DEFAULT_MEMORY_BUDGET, format_bytes
from ..errors import InvalidInputError, MemoryBudgetError


@dataclass
class VoxelModel:
    """Occupancy and colours of a voxel grid.

    Attributes:
        occupied: bool (nx, ny, nz), the voxels not carved.
        coloured: bool (nx, ny, nz), the occupied voxels that got a colour (seen by >= min_views cameras).
        colours: uint8 (nx, ny, nz, 3), their colours (0 elsewhere).
        origin: world position of the centre of voxel (0, 0, 0); voxel (i, j, k) is at origin + size * (i, j, k).
        size: the voxel edge length (scene units).
        carved: voxels carved by photo-consistency (not counting the background test).
    """

    occupied: np.ndarray
    coloured: np.ndarray
    colours: np.ndarray
    origin: np.ndarray
    size: float
    carved: int = 0

    def surface(self) -> np.ndarray:
        """bool (nx, ny, nz): occupied voxels with at least one empty (or outside) 6-neighbour."""
        pad = np.pad(self.occupied, 1, constant_values=False)
        inner = np.ones(self.occupied.shape, bool)
        for axis in range(3):
            for shift in (-1, 1):
                inner &= np.roll(pad, shift, axis=axis)[1:-1, 1:-1, 1:-1]
        return self.occupied & ~inner

    def points(self, surface_only: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) float64 centres and (N, 3) uint8 colours of the coloured voxels (by default only those on the
        surface of the occupied set: a voxel coloured in one sweep can end up enclosed after later carving)."""
        keep = self.coloured & (self.surface() if surface_only else self.occupied)
        idx = np.argwhere(keep)
        return self.origin + self.size * idx.astype(np.float64), self.colours[keep]


# --- kernels ---------------------------------------------------------------------------------------------------

#: The views as the kernels see them: P (n, 3, 4) float64 projections, f (n,) focal lengths in px, sizes (n, 2)
#: int64 (width, height), images (n, H, W, 3) float32 on the 8-bit scale, centres (n, 3) float64.
Cameras = namedtuple("Cameras", "P f sizes images centres")
#: One plane sweep: along ``axis`` (0, 1, 2) in ``direction`` (+1 or -1), with every camera (``use_all``) or only
#: those behind the plane, and the photo-consistency test's threshold, min_views, background and outlier_fraction.
Sweep = namedtuple("Sweep", "axis direction use_all threshold min_views background outlier_fraction")

@njit(cache=True, inline="always")
def _project(P, x, y, z):
    u = P[0, 0] * x + P[0, 1] * y + P[0, 2] * z + P[0, 3]
    v = P[1, 0] * x + P[1, 1] * y + P[1, 2] * z + P[1, 3]
    w = P[2, 0] * x + P[2, 1] * y + P[2, 2] * z + P[2, 3]
    return u, v, w


@njit(cache=True, inline="always")
def _footprint(P, f, sizes, c, x, y, z, half_voxel):
    # pixel rectangle [u0, u1] x [v0, v1] of a voxel in camera c, or u1 < u0 when it does not project inside
    u, v, w = _project(P[c], x, y, z)
    if w <= 0:
        return 0, -1, 0, -1
    u /= w
    v /= w
    r = f[c] * half_voxel / w
    wdt, hgt = sizes[c, 0], sizes[c, 1]
    if u < -0.5 or v < -0.5 or u > wdt - 0.5 or v > hgt - 0.5:
        return 0, -1, 0, -1
    u0 = max(0, int(np.floor(u - r + 0.5)))
    u1 = min(wdt - 1, int(np.floor(u + r + 0.5)))
    v0 = max(0, int(np.floor(v - r + 0.5)))
    v1 = min(hgt - 1, int(np.floor(v + r + 0.5)))
    return u0, u1, v0, v1


@njit(cache=True, parallel=True)
def _silhouette_carve(occupied, origin, size, cams, background):
    P, sizes, images = cams.P, cams.sizes, cams.images
    nx, ny, nz = occupied.shape
    n_cam = P.shape[0]
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                if not occupied[i, j, k]:
                    continue
                x, y, z = origin[0] + size * i, origin[1] + size * j, origin[2] + size * k
                for c in range(n_cam):
                    u, v, w = _project(P[c], x, y, z)
                    if w <= 0:
                        continue
                    ui, vi = int(np.floor(u / w + 0.5)), int(np.floor(v / w + 0.5))
                    if ui < 0 or vi < 0 or ui >= sizes[c, 0] or vi >= sizes[c, 1]:
                        continue
                    if (images[c, vi, ui, 0] <= background and images[c, vi, ui, 1] <= background
                            and images[c, vi, ui, 2] <= background):
                        occupied[i, j, k] = False
                        break


@njit(cache=True, parallel=True)
def _sweep(occupied, coloured, colours, origin, size, cams, sweep):
    # one plane sweep along +-axis; returns the number of voxels carved. The fields are unpacked once, here: arrays
    # taken from a tuple inside the parallel loops would cost a reference count each time.
    P, f, sizes, images, centres = cams.P, cams.f, cams.sizes, cams.images, cams.centres
    axis, direction, use_all = sweep.axis, sweep.direction, sweep.use_all
    threshold, min_views, background = sweep.threshold, sweep.min_views, sweep.background
    outlier_fraction = sweep.outlier_fraction
    dims = occupied.shape
    n_cam = P.shape[0]
    n_layers = dims[axis]
    a1, a2 = (1, 2) if axis == 0 else ((0, 2) if axis == 1 else (0, 1))
    n1, n2 = dims[a1], dims[a2]
    claimed = np.zeros(images.shape[:3], np.bool_)
    layer_ok = np.zeros((n1, n2), np.bool_)
    carved = 0
    half = 0.5 * size
    thr2 = threshold * threshold
    for step in range(n_layers):
        layer = step if direction > 0 else n_layers - 1 - step
        coord = origin[axis] + size * layer
        active = np.zeros(n_cam, np.bool_)
        for c in range(n_cam):
            active[c] = use_all or centres[c, axis] * direction < coord * direction - half
        layer_carved = np.zeros(n1, np.int64)
        for p in prange(n1):
            seen = np.empty((n_cam, 3))
            use = np.zeros(n_cam, np.bool_)
            for q in range(n2):
                layer_ok[p, q] = False
                idx = np.zeros(3, np.int64)
                idx[axis], idx[a1], idx[a2] = layer, p, q
                i, j, k = idx[0], idx[1], idx[2]
                if not occupied[i, j, k]:
                    continue
                x, y, z = origin[0] + size * i, origin[1] + size * j, origin[2] + size * k
                n = 0
                for c in range(n_cam):
                    if not active[c]:
                        continue
                    u0, u1, v0, v1 = _footprint(P, f, sizes, c, x, y, z, half)
                    if u1 < u0:
                        continue
                    m = 0
                    c0 = c1 = c2 = 0.0
                    for vv in range(v0, v1 + 1):
                        for uu in range(u0, u1 + 1):
                            if claimed[c, vv, uu] or (images[c, vv, uu, 0] <= background
                                                      and images[c, vv, uu, 1] <= background
                                                      and images[c, vv, uu, 2] <= background):
                                continue  # hidden, or background seen past the rim (no evidence)
                            c0 += images[c, vv, uu, 0]
                            c1 += images[c, vv, uu, 1]
                            c2 += images[c, vv, uu, 2]
                            m += 1
                    if m == 0:
                        continue
                    seen[n, 0], seen[n, 1], seen[n, 2] = c0 / m, c1 / m, c2 / m
                    use[n] = True
                    n += 1
                if n < min_views:
                    continue
                # drop the views farthest from the mean (at most a fraction of them), then the std of the rest
                n_use = n
                drops = int(outlier_fraction * n)
                while True:
                    s0 = s1 = s2 = 0.0
                    for v in range(n):
                        if use[v]:
                            s0 += seen[v, 0]
                            s1 += seen[v, 1]
                            s2 += seen[v, 2]
                    s0 /= n_use
                    s1 /= n_use
                    s2 /= n_use
                    var = 0.0
                    worst, worst_d = -1, -1.0
                    for v in range(n):
                        if use[v]:
                            dd = (seen[v, 0] - s0) ** 2 + (seen[v, 1] - s1) ** 2 + (seen[v, 2] - s2) ** 2
                            var += dd
                            if dd > worst_d:
                                worst, worst_d = v, dd
                    var /= 3.0 * n_use
                    if var <= thr2 or drops == 0 or n_use <= min_views:
                        break
                    use[worst] = False
                    n_use -= 1
                    drops -= 1
                for v in range(n):
                    use[v] = False
                if var > thr2:
                    occupied[i, j, k] = False
                    coloured[i, j, k] = False
                    layer_carved[p] += 1
                else:
                    layer_ok[p, q] = True
                    coloured[i, j, k] = True
                    colours[i, j, k, 0] = np.uint8(min(255.0, s0 + 0.5))
                    colours[i, j, k, 1] = np.uint8(min(255.0, s1 + 0.5))
                    colours[i, j, k, 2] = np.uint8(min(255.0, s2 + 0.5))
        carved += layer_carved.sum()
        # the consistent voxels of this layer now hide what lies behind them
        for c in prange(n_cam):
            if not active[c]:
                continue
            for p in range(n1):
                for q in range(n2):
                    if not layer_ok[p, q]:
                        continue
                    idx = np.zeros(3, np.int64)
                    idx[axis], idx[a1], idx[a2] = layer, p, q
                    x = origin[0] + size * idx[0]
                    y = origin[1] + size * idx[1]
                    z = origin[2] + size * idx[2]
                    # the whole projection of the cube lies within its bounding sphere's (radius sqrt(3) s / 2)
                    u0, u1, v0, v1 = _footprint(P, f, sizes, c, x, y, z, half * np.sqrt(3.0))
                    for vv in range(v0, v1 + 1):
                        for uu in range(u0, u1 + 1):
                            claimed[c, vv, uu] = True
    return carved


# --- public API ------------------------------------------------------------------------------------------------

def _prepare(scene, bounds, voxel_size, max_voxels, memory_budget):
    if len(scene.views) < 2:
        raise InvalidInputError(f"voxel colouring needs at least two views, got {len(scene.views)}")
    lo, hi = (np.asarray(b, np.float64).ravel() for b in bounds)
    if lo.shape != (3,) or hi.shape != (3,) or not (np.isfinite(lo).all() and np.isfinite(hi).all()) \
            or (hi <= lo).any():
        raise InvalidInputError(f"bounds must be two 3-D corners (min, max) with min < max, got {bounds!r}")
    if voxel_size is None:
        voxel_size = float(np.prod(hi - lo) / max_voxels) ** (1.0 / 3.0)
    if not np.isfinite(voxel_size) or voxel_size <= 0:
        raise InvalidInputError(f"voxel_size must be > 0, got {voxel_size!r}")
    dims = tuple(int(np.ceil(v)) for v in (hi - lo) / voxel_size)
    dims = tuple(max(1, d) for d in dims)
    sizes = np.array([v.size for v in scene.views], np.int64)
    h, w = int(sizes[:, 1].max()), int(sizes[:, 0].max())
    need = int(np.prod(dims)) * 5 + len(scene.views) * h * w * (3 * 4 + 1)
    budget = DEFAULT_MEMORY_BUDGET if memory_budget is None else memory_budget
    if need > budget:
        raise MemoryBudgetError(f"a {dims[0]}x{dims[1]}x{dims[2]} voxel grid over {len(scene.views)} views needs "
                                f"about {format_bytes(need)}, over the {format_bytes(budget)} budget; use a larger "
                                f"voxel_size or fewer or smaller views (scene.scaled)")
    images = np.zeros((len(scene.views), h, w, 3), np.float32)
    for c, v in enumerate(scene.views):
        img = np.asarray(v.image())
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        img = img[:, :, :3].astype(np.float32)
        if v.image().dtype == np.uint16:
            img /= 257.0
        images[c, :img.shape[0], :img.shape[1]] = img
    P = np.stack([v.P for v in scene.views]).astype(np.float64)
    f = np.array([v.K[0, 0] for v in scene.views], np.float64)
    centres = np.stack([v.center for v in scene.views]).astype(np.float64)
    origin = lo + 0.5 * voxel_size
    return dims, float(voxel_size), origin, Cameras(P, f, sizes, images, centres)


def _check_threshold(threshold, min_views, outlier_fraction):
    if not 0 <= outlier_fraction < 1:
        raise InvalidInputError(f"outlier_fraction must be in [0, 1), got {outlier_fraction!r}")
    if not np.isfinite(threshold) or threshold < 0:
        raise InvalidInputError(f"threshold (colour std, 8-bit units) must be >= 0, got {threshold!r}")
    if isinstance(min_views, bool) or not isinstance(min_views, (int, np.integer)) or min_views < 2:
        raise InvalidInputError(f"min_views must be an integer >= 2, got {min_views!r}")


def detect_background(images: np.ndarray, sizes: np.ndarray, level: float = 20.0, share: float = 0.95):
    """``level`` when every view's image border is dark (at least ``share`` of its border pixels have every
    channel <= ``level``: an object shot on black, as the Middlebury rings), else None."""
    for c in range(len(images)):
        w, h = sizes[c]
        img = images[c, :h, :w]
        border = np.concatenate([img[0], img[-1], img[:, 0], img[:, -1]])
        if np.mean(border.max(axis=1) <= level) < share:
            return None
    return level


def _start(scene, bounds, voxel_size, max_voxels, background, memory_budget):
    dims, size, origin, cams = _prepare(scene, bounds, voxel_size, max_voxels, memory_budget)
    if isinstance(background, str):
        if background != "auto":
            raise InvalidInputError(f"background must be a number, None or 'auto', got {background!r}")
        background = detect_background(cams.images, cams.sizes)
    occupied = np.ones(dims, np.bool_)
    if background is not None:
        _silhouette_carve(occupied, origin, size, cams, float(background))
    coloured = np.zeros(dims, np.bool_)
    colours = np.zeros(dims + (3,), np.uint8)
    return occupied, coloured, colours, origin, size, cams, background


def voxel_colouring(scene, bounds, voxel_size: float | None = None, threshold: float = 40.0, min_views: int = 2,
                    background: float | str | None = "auto", outlier_fraction: float = 0.25,
                    max_voxels: int = 2_000_000, memory_budget: int | None = None) -> VoxelModel:
    """Voxel colouring in one sweep (Seitz & Dyer 1999); see the module docstring.

    Args:
        scene: a :class:`stereodepth.mvs.Scene` (views with cameras and images).
        bounds: (min corner, max corner) of the box to reconstruct, world units.
        voxel_size: voxel edge (world units); default: the size that gives about ``max_voxels`` voxels.
        threshold: largest colour standard deviation across views (8-bit units) of a consistent voxel; 40 (the
            best of 25 and 40 on the Middlebury SparseRings, benchmarks/voxels.py).
        outlier_fraction: at most this share of the views, the farthest from the mean colour, is left out of the
            test (grazing views mix in the rim and the background); 0.25.
        min_views: views needed to decide a voxel; 2.
        background: pixels with every channel <= this are background (silhouette carving); None = off; "auto"
            (default): 20 when every image's border is dark (:func:`detect_background`), else off.
    Raises InvalidInputError when the cameras are not all on one side of the box along some axis.
    """
    _check_threshold(threshold, min_views, outlier_fraction)
    state = _start(scene, bounds, voxel_size, max_voxels, background, memory_budget)
    occupied, coloured, colours, origin, size, cams, background = state
    bg = -1.0 if background is None else float(background)
    lo, hi = origin - 0.5 * size, origin + size * (np.array(occupied.shape) - 0.5)
    axis = direction = None
    centres = cams.centres
    for ax in np.argsort(-np.abs(centres.mean(axis=0) - 0.5 * (lo + hi))):
        if (centres[:, ax] < lo[ax]).all():
            axis, direction = int(ax), 1
            break
        if (centres[:, ax] > hi[ax]).all():
            axis, direction = int(ax), -1
            break
    if axis is None:
        raise InvalidInputError("voxel colouring needs every camera on the same side of the box along some axis "
                                "(the ordinal visibility constraint); these cameras surround it: use space_carving")
    sweep = Sweep(axis=axis, direction=direction, use_all=True, threshold=float(threshold), min_views=int(min_views),
                  background=bg, outlier_fraction=float(outlier_fraction))
    carved = _sweep(occupied, coloured, colours, origin, size, cams, sweep)
    return VoxelModel(occupied, coloured, colours, origin, size, int(carved))


def space_carving(scene, bounds, voxel_size: float | None = None, threshold: float = 40.0, min_views: int = 2,
                  background: float | str | None = "auto", outlier_fraction: float = 0.25, max_rounds: int = 3,
                  max_voxels: int = 2_000_000,
                  memory_budget: int | None = None, progress=None) -> VoxelModel:
    """Space carving by multi-plane sweeps (Kutulakos & Seitz 2000), for any camera layout; see the module
    docstring. Arguments as :func:`voxel_colouring`, plus ``max_rounds`` (rounds of six sweeps; stops early when a
    round carves nothing) and ``progress`` (called with (round, sweep) before each sweep). The colours are those of
    the last sweep that saw each voxel from ``min_views`` cameras."""
    _check_threshold(threshold, min_views, outlier_fraction)
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, (int, np.integer)) or max_rounds < 1:
        raise InvalidInputError(f"max_rounds must be an integer >= 1, got {max_rounds!r}")
    state = _start(scene, bounds, voxel_size, max_voxels, background, memory_budget)
    occupied, coloured, colours, origin, size, cams, background = state
    bg = -1.0 if background is None else float(background)
    total = 0
    for rnd in range(max_rounds):
        carved_round = 0
        for s, (axis, direction) in enumerate([(0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1)]):
            if progress is not None:
                progress(rnd, s)
            sweep = Sweep(axis=axis, direction=direction, use_all=False, threshold=float(threshold),
                          min_views=int(min_views), background=bg, outlier_fraction=float(outlier_fraction))
            carved_round += _sweep(occupied, coloured, colours, origin, size, cams, sweep)
        total += carved_round
        if carved_round == 0:
            break
    return VoxelModel(occupied, coloured & occupied, colours, origin, size, int(total))


def scene_bounds(scene, samples: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """A box around what every view sees within its depth range: the bounding box of the points of a
    ``samples``^3 grid (over the box of all views' frusta) that project inside every image with a depth in range."""
    corners = []
    for i, v in enumerate(scene.views):
        near, far = scene.depth_range_of(i)
        w, h = v.size
        uv = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1], [(w - 1) / 2, (h - 1) / 2]], np.float64)
        rays = np.c_[uv, np.ones(len(uv))] @ np.linalg.inv(v.K).T
        for d in (near, far):
            corners.append((rays * d - v.t) @ v.R)
    corners = np.concatenate(corners)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    g = [np.linspace(lo[a], hi[a], samples) for a in range(3)]
    X = np.stack(np.meshgrid(*g, indexing="ij"), axis=-1).reshape(-1, 3)
    keep = np.ones(len(X), bool)
    for i, v in enumerate(scene.views):
        near, far = scene.depth_range_of(i)
        uv, z = v.project(X)
        w, h = v.size
        with np.errstate(invalid="ignore"):
            keep &= (z >= near) & (z <= far) & (uv[:, 0] >= -0.5) & (uv[:, 0] <= w - 0.5) & (uv[:, 1] >= -0.5) \
                & (uv[:, 1] <= h - 0.5)
    if not keep.any():
        raise InvalidInputError("no point of space is seen by every view within the depth range; give bounds")
    step = (hi - lo) / (samples - 1)
    return X[keep].min(axis=0) - step, X[keep].max(axis=0) + step
