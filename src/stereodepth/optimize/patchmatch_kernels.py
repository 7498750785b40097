"""Numba kernels of PatchMatch Stereo (:mod:`stereodepth.optimize.patchmatch_stereo`): the cost of one plane at one
pixel and the passes over a view (random initialisation, directional propagation sweeps, view propagation with
plane refinement).

Parameters travel as typed named tuples instead of long positional lists: :class:`KernelParams` holds the scalars
of a run, :class:`ViewArrays` one view's arrays (image, x gradient, census codes, support distances) and its sign.

The cost of plane f = (a, b, c) at p sums, over the window samples q (every ``stride``-th pixel of radius
``radius``, those inside the image),

    m(p, f) = sum_q w(p, q) rho(q, x_q - s (a x_q + b y_q + c)),    w(p, q) = exp(-min(||I_p - I_q||_1, 255) / gamma),

one window row at a time. The support distances are computed once per view (:func:`support_distances`, uint8 per
window sample: distances beyond 255 8-bit units count as 255, a weight under exp(-255 / gamma)), so a tested plane
costs only the match side: in a window row y_q the match x' = (1 - s a) x_q - s (b y_q + c) is linear in x_q, and
the row's samples are contiguous loads of the reference view. Sums are float32, and a plane stops being summed at
the first row where its partial sum reaches the best cost so far (costs only grow).

With the census alone (the ``slanted`` preset) rho is the Hamming distance of the census codes interpolated between
the two columns around x'; :func:`with_hamming` tabulates each view's distances to the other view's columns once
(uint8 (H, W, n), the n column offsets a window of an in-range plane can reach), so a sample reads two adjacent
bytes instead of three 64-bit codes and two popcounts; a row that leaves the table reads the codes. The distances
are the same integers, so the costs are the same to float32 rounding.

The match is the one-source case of a plane-induced homography (a rectified pair maps x to x - s d with d affine
in x and y): :func:`stereodepth.cost.plane_window.rectified_homography`, shared with multi-view PatchMatch. With
``KernelParams.ncc`` the cost of a plane is multi-view PatchMatch's cost itself for that one source: 1 - the
bilateral-weighted NCC of the gray views under that homography
(:func:`stereodepth.cost.plane_window.rectified_ncc_cost`), over the window samples of :attr:`ViewArrays.window`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from ..cost.bits import popcount64
from ..cost.plane_window import FAST, clamped_column, rectified_homography, rectified_ncc_cost, rectified_row

#: the cost of a plane the NCC cost cannot judge (a flat reference window, or one the other view hardly sees)
NCC_INVALID = 2.0


class KernelParams(NamedTuple):
    """The scalars of one PatchMatch run (see :func:`stereodepth.optimize.patchmatch_stereo.patchmatch_planes`)."""

    d_lo: float
    d_hi: float
    max_slope: float
    radius: int
    stride: int
    alpha: float
    tau_colour: float
    tau_gradient: float
    ad_weight: float
    census_weight: float
    seed: int
    min_dz: float
    refine_start: float  # the first perturbation of the disparity, as a fraction of (d_hi - d_lo) / 2
    subsample: int  # sum every subsample-th window row and column of the stride grid (1: the whole window)
    ncc: bool = False  # the cost: 1 - weighted NCC of the gray views (ViewArrays.gray ...) instead of rho
    refine_dz: float = 0.0  # the first perturbation of the disparity in px (0: refine_start's fraction instead)


_NONE2 = np.zeros((0, 0), np.float32)


class ViewArrays(NamedTuple):
    """One view: float32 (H, W, C) image, float32 (H, W) x gradient, uint64 (H, W) census codes, uint8 (H, W, S)
    support distances (S window samples), its sign s (+1 left, -1 right) and index (0 left, 1 right). For the NCC
    cost (empty otherwise): float32 (H, W) ``gray`` in [0, 1], the window offsets ``window`` (S, 2) as (dy, dx),
    float32 (H, W, S) bilateral ``weights`` and their (H, W) sum ``wsum``, weighted ``mean`` and ``std``
    (:func:`stereodepth.cost.plane_window.bilateral_weights`). Optionally the census Hamming distances to the other
    view as a uint8 (H, W, T) ``hamming`` table, T columns from offset ``hamming_lo`` (:func:`with_hamming`)."""

    image: np.ndarray
    grad: np.ndarray
    codes: np.ndarray
    support: np.ndarray
    sign: float
    index: int
    gray: np.ndarray = _NONE2
    window: np.ndarray = np.zeros((0, 2), np.int64)
    weights: np.ndarray = np.zeros((0, 0, 0), np.float32)
    wsum: np.ndarray = _NONE2
    mean: np.ndarray = _NONE2
    std: np.ndarray = _NONE2
    hamming: np.ndarray = np.zeros((0, 0, 0), np.uint8)
    hamming_lo: int = 0


@njit(cache=True, inline="always")
def uniform(seed, counter):
    """splitmix64 of (seed, counter): a uniform float in [0, 1)."""
    z = np.uint64(counter) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(seed) * np.uint64(0xD1B54A32D192ED03)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, parallel=True)
def support_distances(image, radius, stride):
    """uint8 (H, W, S): min(int(||I_p - I_q||_1), 255) for the S = side^2 window samples q of every pixel p (row
    by row; 255 where q leaves the image, never read)."""
    h, w, nch = image.shape
    side = (2 * radius) // stride + 1
    out = np.full((h, w, side * side), 255, np.uint8)
    for y in prange(h):
        for x in range(w):
            for iy in range(side):
                yy = y - radius + iy * stride
                if yy < 0 or yy >= h:
                    continue
                for ix in range(side):
                    xx = x - radius + ix * stride
                    if xx < 0 or xx >= w:
                        continue
                    dist = np.float32(0.0)
                    for ch in range(nch):
                        dist += abs(image[y, x, ch] - image[yy, xx, ch])
                    out[y, x, iy * side + ix] = min(int(dist), 255)
    return out


@njit(cache=True, inline="always")
def _first_last(p, n, radius, stride):
    # indices of the first and last window samples p - radius + i * stride inside [0, n)
    i0 = 0 if p >= radius else (radius - p + stride - 1) // stride
    i1 = (2 * radius) // stride
    if p - radius + i1 * stride > n - 1:
        i1 = (n - 1 - p + radius) // stride
    return i0, i1


@njit(cache=True, fastmath=True, inline="always")
def _census_row(rk, ok, sup, lut, xs, i0, i1, sub, s, side_off, k, off, wmax, w):
    # sum over one window row of w(p, q) * Hamming(census_q, census_x') interpolated between the two columns (the
    # codes path; _table_row is its table twin, kept apart for Numba's cache)
    row = np.float32(0.0)
    for i in range(i0, i1 + 1, sub):
        xx = xs + i * s
        x0, x1, f = clamped_column(k, off, xx, wmax, w)
        h0 = np.int64(popcount64(rk[xx] ^ ok[x0]))  # signed: one instruction to float, uint64 is several
        h1 = np.int64(popcount64(rk[xx] ^ ok[x1]))
        row += lut[sup[side_off + i]] * (np.float32(h0) + f * np.float32(h1 - h0))
    return row


@njit(cache=True, fastmath=True, inline="always")
def _table_row(tab, lo, sup, lut, xs, i0, i1, sub, s, side_off, k, off, wmax, w):
    # _census_row with the two Hamming distances read from the view's table (two adjacent bytes instead of three
    # codes and two popcounts), for a row whose columns all lie in the table (_in_table); the two stay apart because
    # Numba does not cache a kernel that takes the sample source as a function argument
    row = np.float32(0.0)
    for i in range(i0, i1 + 1, sub):
        xx = xs + i * s
        x0, x1, f = clamped_column(k, off, xx, wmax, w)
        t = np.uint64(x0 - xx - lo)  # unsigned: no negative-index wraparound
        ux = np.uint64(xx)
        h0 = np.int64(tab[ux, t])
        h1 = np.int64(tab[ux, t + np.uint64(1)])
        row += lut[sup[np.uint64(side_off + i)]] * (np.float32(h0) + f * np.float32(h1 - h0))
    return row


@njit(cache=True, fastmath=True, inline="always")
def _in_table(n, lo, xa, xb, k, off):
    # whether every match of the row from column xa to xb reads table columns 0 .. n - 1: x' - x is affine in x
    # (floor and float32 rounding move it by less than 1 between the ends), the clamp to the image only moves it
    # towards 0, which the table holds
    ta = np.floor(k * np.float32(xa) + off) - xa - lo
    tb = np.floor(k * np.float32(xb) + off) - xb - lo
    return min(ta, tb) >= 1 and max(ta, tb) <= n - 3


@njit(cache=True, parallel=True)
def hamming_table(codes, other, lo, n):
    """uint8 (H, W, n): Hamming(codes[y, x], other[y, clip(x + lo + t, 0, W - 1)]) for t = 0 .. n - 1, the census
    distances of every pixel to the other view's columns x + lo .. x + lo + n - 1, clamped at the border as the
    plane cost clamps its match."""
    h, w = codes.shape
    out = np.empty((h, w, n), np.uint8)
    for y in prange(h):
        for x in range(w):
            c = codes[y, x]
            for t in range(n):
                out[y, x, t] = np.uint8(popcount64(c ^ other[y, min(max(x + lo + t, 0), w - 1)]))
    return out


def hamming_columns(sign: float, prm: KernelParams) -> tuple[int, int]:
    """(lo, n): the other view's columns x + lo .. x + lo + n - 1 that a plane cost at a window sample x can read,
    for planes whose disparity lies in [d_lo, d_hi] at the window centre: a sample radius px away in x and y moves
    it by at most 2 max_slope radius, and the match x - sign d reads the two columns around it (with a margin for
    float32 rounding, and always the offset 0, where the clamp to the image moves a match)."""
    m = 2.0 * prm.max_slope * prm.radius
    ends = (-sign * (prm.d_lo - m), -sign * (prm.d_hi + m))
    lo = min(int(np.floor(min(ends))) - 2, -2)
    return lo, max(int(np.floor(max(ends))), 0) + 4 - lo


def with_hamming(views: list, prm: KernelParams, max_bytes: float = float("inf")) -> list:
    """Both views with their census Hamming tables (:func:`hamming_table`) where the cost is the census alone
    (``ad_weight`` 0, the ``slanted`` preset) and the two tables fit in ``max_bytes``: a window sample then costs
    two byte loads instead of three 64-bit loads and two popcounts. H W n bytes per view (n about d_hi - d_lo +
    4 max_slope radius + 6); otherwise the views as they are (the same costs, from the codes)."""
    h, w = views[0].codes.shape
    ns = [hamming_columns(v.sign, prm)[1] for v in views]
    if prm.ncc or prm.ad_weight != 0 or prm.census_weight <= 0 or h * w * sum(ns) > max_bytes:
        return views
    out = []
    for v in range(2):
        lo, n = hamming_columns(views[v].sign, prm)
        out.append(views[v]._replace(hamming=hamming_table(views[v].codes, views[1 - v].codes, lo, n),
                                     hamming_lo=lo))
    return out


@njit(cache=True, fastmath=FAST)
def ncc_plane_cost(ref, oth, prm, y, x, a, b, c):
    """1 - weighted NCC of the plane (a, b, c) at (x, y) (float32; NCC_INVALID where it cannot be judged)."""
    return np.float32(rectified_ncc_cost(ref.gray, oth.gray, ref.weights[y, x], ref.wsum[y, x], ref.mean, ref.std,
                                         ref.window, prm.radius, y, x, a, b, c, ref.sign, NCC_INVALID))


@njit(cache=True, fastmath=True)
def plane_cost(ref, oth, prm, lut, y, x, a, b, c, bound):
    """m(p, f) of the module docstring (float32), or a partial sum >= ``bound`` once the plane cannot win; with
    ``prm.ncc`` the NCC cost (:func:`ncc_plane_cost`)."""
    if prm.ncc:
        return ncc_plane_cost(ref, oth, prm, y, x, a, b, c)
    h, w = ref.codes.shape
    r, s = prm.radius, prm.stride
    side = (2 * r) // s + 1
    iy0, iy1 = _first_last(y, h, r, s)
    ix0, ix1 = _first_last(x, w, r, s)
    sub = prm.subsample
    iy0, ix0 = (iy0 + sub - 1) // sub * sub, (ix0 + sub - 1) // sub * sub  # the same grid at every pixel
    hm = rectified_homography(a, b, c, ref.sign)
    wmax = np.float32(w - 1)
    beta = np.float32(prm.census_weight)
    wc = np.float32(prm.ad_weight * (1.0 - prm.alpha))
    wg = np.float32(prm.ad_weight * prm.alpha)
    tau_c, tau_g = np.float32(prm.tau_colour), np.float32(prm.tau_gradient)
    nch = ref.image.shape[2]
    sup = ref.support[y, x]
    n_tab, lo = ref.hamming.shape[2], ref.hamming_lo
    tabled = n_tab > 0
    total = np.float32(0.0)
    for iy in range(iy0, iy1 + 1, sub):
        yy = y - r + iy * s
        k, off = rectified_row(hm, yy)
        if wc + wg == 0 and tabled and _in_table(n_tab, lo, x - r + ix0 * s, x - r + ix1 * s, k, off):
            total += beta * _table_row(ref.hamming[yy], lo, sup, lut, x - r, ix0, ix1, sub, s, iy * side, k, off,
                                       wmax, w)
        elif wc + wg == 0:  # census alone (the slanted preset)
            total += beta * _census_row(ref.codes[yy], oth.codes[yy], sup, lut, x - r, ix0, ix1, sub, s,
                                        iy * side, k, off, wmax, w)
        else:
            rk, ok = ref.codes[yy], oth.codes[yy]
            for ix in range(ix0, ix1 + 1, sub):
                xx = x - r + ix * s
                x0, x1, f = clamped_column(k, off, xx, wmax, w)
                rho = np.float32(0.0)
                if beta > 0:
                    h0 = np.int64(popcount64(rk[xx] ^ ok[x0]))
                    h1 = np.int64(popcount64(rk[xx] ^ ok[x1]))
                    rho = beta * (np.float32(h0) + f * np.float32(h1 - h0))
                col = np.float32(0.0)
                for ch in range(nch):
                    v0, v1 = oth.image[yy, x0, ch], oth.image[yy, x1, ch]
                    col += abs(ref.image[yy, xx, ch] - (v0 + f * (v1 - v0)))
                g0, g1 = oth.grad[yy, x0], oth.grad[yy, x1]
                g = abs(ref.grad[yy, xx] - (g0 + f * (g1 - g0)))
                rho += wc * min(col, tau_c) + wg * min(g, tau_g)
                total += lut[sup[iy * side + ix]] * rho
        if total >= bound:  # costs only grow: this plane cannot win any more
            return total
    return total


@njit(cache=True, inline="always")
def _in_range(a, b, c, x, y, prm):
    d = a * x + b * y + c
    return d >= prm.d_lo and d <= prm.d_hi and abs(a) <= prm.max_slope and abs(b) <= prm.max_slope


@njit(cache=True, parallel=True)
def init_planes(planes, cost, ref, oth, prm, lut):
    """Random planes (a disparity uniform in the range, a random unit normal within ``max_slope``) and their costs."""
    h, w = cost.shape
    min_nz = 1.0 / np.sqrt(1.0 + 2.0 * prm.max_slope * prm.max_slope)
    for y in prange(h):
        for x in range(w):
            base = ((y * w + x) * 2 + ref.index) * 4
            z0 = prm.d_lo + (prm.d_hi - prm.d_lo) * uniform(prm.seed, base)
            nz = min_nz + (1.0 - min_nz) * uniform(prm.seed, base + 1)  # uniform on the cap of allowed normals
            phi = 2.0 * np.pi * uniform(prm.seed, base + 2)
            r = np.sqrt(max(0.0, 1.0 - nz * nz))
            a = max(-prm.max_slope, min(prm.max_slope, -r * np.cos(phi) / nz))
            b = max(-prm.max_slope, min(prm.max_slope, -r * np.sin(phi) / nz))
            c = z0 - a * x - b * y
            planes[y, x, 0], planes[y, x, 1], planes[y, x, 2] = a, b, c
            cost[y, x] = plane_cost(ref, oth, prm, lut, y, x, a, b, c, np.float32(np.inf))


@njit(cache=True, parallel=True)
def score_planes(planes, cost, ref, oth, prm, lut):
    """The cost of every pixel's current plane (after a change of ``prm.subsample``)."""
    h, w = cost.shape
    for y in prange(h):
        for x in range(w):
            cost[y, x] = plane_cost(ref, oth, prm, lut, y, x, planes[y, x, 0], planes[y, x, 1], planes[y, x, 2],
                                    np.float32(np.inf))


@njit(cache=True, parallel=True)
def sweep(planes, cost, ref, oth, prm, lut, along_rows, reverse, changed, tested, pass_id):
    """One directional propagation sweep: each pixel tries its predecessor's (already updated) plane; rows (or
    columns) are independent, so they run in parallel.

    ``changed[y, x]`` is the pass that last changed the plane at (y, x), ``tested[y, x, k]`` the pass in which
    (y, x) last tried its predecessor of direction k: a predecessor unchanged since then is not tried again (its
    cost at (y, x) is the same, and the cost it lost to has only fallen since), so skipping it changes nothing."""
    h, w = cost.shape
    n_lines, length = (h, w) if along_rows else (w, h)
    step = -1 if reverse else 1
    k = 2 * int(along_rows) + int(reverse)
    for line in prange(n_lines):
        li = np.int64(line)
        for i in range(1, length):
            j = np.int64(length - 1 - i if reverse else i)
            if along_rows:
                y, x, py, px = li, j, li, j - step
            else:
                y, x, py, px = j, li, j - step, li
            if changed[py, px] < tested[y, x, k]:
                continue  # tried already, and lost
            tested[y, x, k] = pass_id
            a, b, c = planes[py, px, 0], planes[py, px, 1], planes[py, px, 2]
            if a == planes[y, x, 0] and b == planes[y, x, 1] and c == planes[y, x, 2]:
                continue  # already this pixel's plane (common once a region has converged)
            if not _in_range(a, b, c, x, y, prm):
                continue
            m = plane_cost(ref, oth, prm, lut, y, x, a, b, c, cost[y, x])
            if m < cost[y, x]:
                cost[y, x] = m
                planes[y, x, 0], planes[y, x, 1], planes[y, x, 2] = a, b, c
                changed[y, x] = pass_id


@njit(cache=True, parallel=True)
def refine_planes(planes, cost, other_planes, ref, oth, prm, lut, iteration, changed, pass_id):
    """View propagation and plane refinement; every pixel reads only its own plane and the other view's planes
    (``changed``: as in :func:`sweep`)."""
    h, w = cost.shape
    sign = ref.sign
    for y in prange(h):
        for x in range(w):
            best = cost[y, x]
            ba, bb, bc = planes[y, x, 0], planes[y, x, 1], planes[y, x, 2]
            # view propagation: the other view's pixel that p's disparity points to
            d = ba * x + bb * y + bc
            xo = int(np.floor(x - sign * d + 0.5))
            if 0 <= xo < w:
                oa, ob, oc = other_planes[y, xo, 0], other_planes[y, xo, 1], other_planes[y, xo, 2]
                den = 1.0 + sign * oa  # this view's x = x_o + sign d
                if abs(den) > 1e-6:
                    a, b, c = oa / den, ob / den, oc / den
                    if _in_range(a, b, c, x, y, prm):
                        m = plane_cost(ref, oth, prm, lut, y, x, a, b, c, best)
                        if m < best:
                            best, ba, bb, bc = m, a, b, c
            # plane refinement: random perturbations of shrinking size
            dz = prm.refine_dz if prm.refine_dz > 0 else prm.refine_start * 0.5 * (prm.d_hi - prm.d_lo)
            dn = prm.refine_start
            base = ((((y * w + x) * 2 + ref.index) * 64 + iteration) * 64 + 1) * 4 * 64
            draw = 0
            while dz >= prm.min_dz:
                z0 = ba * x + bb * y + bc
                norm = np.sqrt(ba * ba + bb * bb + 1.0)
                nx, ny, nz = -ba / norm, -bb / norm, 1.0 / norm
                z1 = z0 + dz * (2.0 * uniform(prm.seed, base + draw) - 1.0)
                nx += dn * (2.0 * uniform(prm.seed, base + draw + 1) - 1.0)
                ny += dn * (2.0 * uniform(prm.seed, base + draw + 2) - 1.0)
                nz += dn * (2.0 * uniform(prm.seed, base + draw + 3) - 1.0)
                draw += 4
                dz *= 0.5
                dn *= 0.5
                nn = np.sqrt(nx * nx + ny * ny + nz * nz)
                if nz < 1e-9 * nn or z1 < prm.d_lo or z1 > prm.d_hi:
                    continue
                a, b = -nx / nz, -ny / nz
                if abs(a) > prm.max_slope or abs(b) > prm.max_slope:
                    continue
                c = z1 - a * x - b * y
                m = plane_cost(ref, oth, prm, lut, y, x, a, b, c, best)
                if m < best:
                    best, ba, bb, bc = m, a, b, c
            if best < cost[y, x]:
                planes[y, x, 0], planes[y, x, 1], planes[y, x, 2] = ba, bb, bc
                cost[y, x] = best
                changed[y, x] = pass_id
