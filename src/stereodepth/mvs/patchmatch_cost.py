"""The cost of a plane in multi-view PatchMatch: Numba kernels and their typed arguments (see mvs/patchmatch.py
for the method and its references).

Per reference pixel p the state is a plane: z-depth ``z`` and unit normal ``n`` (reference frame, facing the
camera). For source s with relative pose (R_s, t_s) the plane maps a reference pixel q to ``H_s q`` with
``H_s = A_s - b_s mᵀ``, ``A_s = K_s R_s K_r⁻¹``, ``b_s = K_s t_s``, ``m = nᵀ K_r⁻¹ / d`` and ``d = -z nᵀK_r⁻¹p``
(mvs/homography.py). The cost of a source is 1 - NCC with bilateral weights over a window sampled every
``step`` pixels; the pixel's cost is the mean of the best ``k`` costs of the sources that see the whole window
(MIN_SHARE of its weight), leaving out those more than OCCLUSION_GAP worse than the best. Where no source does
(near the border of the views that see the pixel), the sources that see at least PARTIAL_SHARE of it count
instead, each with the NCC over the part it sees.

The kernels take two named tuples instead of long positional lists: :class:`CostData` (the arrays of one
reference view and its sources) and :class:`CostConfig` (the window and the cost's switches).

Speed (benchmarks/speed_mvs.py): a window that lies inside the reference image and whose four corners map inside
the source (with a positive depth) lies inside it entirely, since the plane's homography maps the square window
to the convex quadrilateral of its corners' images. Such a window takes a branch-free loop: no per-sample bounds
tests, and the window's weight sum comes precomputed.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

INVALID = 2.0
#: the share of the window weight that must land inside a source image for it to count
MIN_SHARE = 0.999
#: the share that lets a source count where no source sees the whole window
PARTIAL_SHARE = 0.5
UNSEEN = 1e30  # a source's cost where the window falls outside it or it is flat: left out of the best-k mean
PARTLY = 2e30  # UNSEEN, but PARTIAL_SHARE of the window lands in the source
# the floating-point liberties of the hot cost kernels: reassociation and contraction, never "no NaN / inf"
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}
#: a source whose cost exceeds the best source's by more than this is taken as occluded and left out of the
#: best-k mean (temple ring: 95.8 -> 97.3 % of fused points in all silhouettes; benchmarks/RESULTS.md)
OCCLUSION_GAP = 0.3
#: px kept clear of a source's last column and row by the branch-free window test (rounding inside the window)
_EDGE = 1e-3


class CostData(NamedTuple):
    """The arrays the cost of one reference view needs.

    ``ref`` (H, W) float32 gray; ``window`` (n_win, 2) int64 the sample offsets (dy, dx); ``weights`` (H, W, n_win) float32 bilateral weights (0 outside the image),
    ``wsum``/``mean``/``std`` (H, W) float32 their sum and the weighted mean and standard deviation of ``ref``;
    ``Kr``/``Kri`` the reference intrinsics and inverse; per source s: ``A``/``b`` the homography terms,
    ``srcs`` (S, Hmax, Wmax) float32 gray, ``sizes`` (S, 2) int64 (width, height), ``src_depth`` (S, Hmax, Wmax)
    float32 first-pass depths (geometric consistency only; NaN = none), ``Rr``/``tr`` the relative pose,
    ``Ks``/``Ksi`` the intrinsics and inverse.
    """
    ref: np.ndarray
    window: np.ndarray
    weights: np.ndarray
    wsum: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    Kr: np.ndarray
    Kri: np.ndarray
    A: np.ndarray
    b: np.ndarray
    srcs: np.ndarray
    sizes: np.ndarray
    src_depth: np.ndarray
    Rr: np.ndarray
    tr: np.ndarray
    Ks: np.ndarray
    Ksi: np.ndarray


class CostConfig(NamedTuple):
    """The window's ``radius`` (its samples are :attr:`CostData.window`, none farther out), the ``best_k`` mean,
    and geometric consistency: ``geo`` adds ``lam * min(e_fb, max_err)`` to each source's cost."""
    radius: int
    best_k: int
    geo: bool
    lam: float
    max_err: float


@njit(cache=True)
def bilateral_weights(ref, window, sigma_spatial, sigma_color, weights, wsum, mean, std):
    """Per pixel: the bilateral weights of its window samples (offsets ``window`` (n, 2) as (dy, dx); 0 outside
    the image), their sum, and the weighted mean and standard deviation of the reference values under them."""
    h, w = ref.shape
    for y in range(h):
        for x in range(w):
            c = ref[y, x]
            sw = 0.0
            s1 = 0.0
            s2 = 0.0
            for k in range(window.shape[0]):
                dy, dx = window[k, 0], window[k, 1]
                yy, xx = y + dy, x + dx
                wt = np.float32(0.0)
                if 0 <= yy < h and 0 <= xx < w:
                    v = ref[yy, xx]
                    wt = np.float32(np.exp(-(dx * dx + dy * dy) / (2 * sigma_spatial ** 2)
                                           - (v - c) ** 2 / (2 * sigma_color ** 2)))
                    sw += wt
                    s1 += wt * v
                    s2 += wt * v * v
                weights[y, x, k] = wt
            m = s1 / sw
            wsum[y, x] = sw
            mean[y, x] = m
            std[y, x] = np.sqrt(max(s2 / sw - m * m, 0.0))


@njit(cache=True, inline="always")
def _bilinear(img, hs, ws, u, v):
    x0 = int(np.floor(u))
    y0 = int(np.floor(v))
    fx = u - x0
    fy = v - y0
    if x0 < 0 or y0 < 0 or x0 + 1 >= ws or y0 + 1 >= hs:
        return -1.0
    return ((1 - fy) * ((1 - fx) * img[y0, x0] + fx * img[y0, x0 + 1])
            + fy * ((1 - fx) * img[y0 + 1, x0] + fx * img[y0 + 1, x0 + 1]))


@njit(cache=True, inline="always")
def _inside(h00, h01, h02, h10, h11, h12, h20, h21, h22, qx, qy, ws, hs):
    hz = h20 * qx + h21 * qy + h22
    if hz <= 1e-9:
        return False
    u = (h00 * qx + h01 * qy + h02) / hz
    v = (h10 * qx + h11 * qy + h12) / hz
    return 0.0 <= u < ws - 1 - _EDGE and 0.0 <= v < hs - 1 - _EDGE


@njit(cache=True, inline="always")
def _ncc_cost(sw, s1, s2, sr, mu_r, sd_r):
    ms = s1 / sw
    var_s = s2 / sw - ms * ms
    if var_s <= 1e-10 or sd_r <= 1e-5:
        return UNSEEN
    ncc = (sr / sw - mu_r * ms) / (sd_r * np.sqrt(var_s))
    return 1.0 - min(max(ncc, -1.0), 1.0)


def _source_cost_kernel(partial: bool):
    """The per-source cost, compiled with ``partial`` fixed (the full-window variant, the hot one, without the
    reference sums the partial one needs)."""

    @njit(inline="always")
    def source_cost(s, y, x, m0, m1, m2, d, radius, mu_r, sd_r):
        """1 - weighted NCC of source s under the plane (m0, m1, m2); UNSEEN where less than MIN_SHARE of the
        window weight lands in the source (PARTLY if PARTIAL_SHARE does) or a side is flat. ``partial``:
        PARTIAL_SHARE is enough, with the reference statistics of the part the source sees."""
        hs, ws = d.sizes[s, 1], d.sizes[s, 0]
        img = d.srcs[s]
        ref = d.ref
        wts = d.weights[y, x]
        win = d.window
        n_win = win.shape[0]
        # the plane's homography H = A - b m^T (rows h0, h1, h2), applied to each window pixel
        A, b = d.A, d.b
        h00, h01, h02 = A[s, 0, 0] - b[s, 0] * m0, A[s, 0, 1] - b[s, 0] * m1, A[s, 0, 2] - b[s, 0] * m2
        h10, h11, h12 = A[s, 1, 0] - b[s, 1] * m0, A[s, 1, 1] - b[s, 1] * m1, A[s, 1, 2] - b[s, 1] * m2
        h20, h21, h22 = A[s, 2, 0] - b[s, 2] * m0, A[s, 2, 1] - b[s, 2] * m1, A[s, 2, 2] - b[s, 2] * m2
        s1 = 0.0
        s2 = 0.0
        sr = 0.0
        hr, wr = ref.shape
        if not partial and radius <= y < hr - radius and radius <= x < wr - radius and \
                _inside(h00, h01, h02, h10, h11, h12, h20, h21, h22, x - radius, y - radius, ws, hs) and \
                _inside(h00, h01, h02, h10, h11, h12, h20, h21, h22, x + radius, y - radius, ws, hs) and \
                _inside(h00, h01, h02, h10, h11, h12, h20, h21, h22, x - radius, y + radius, ws, hs) and \
                _inside(h00, h01, h02, h10, h11, h12, h20, h21, h22, x + radius, y + radius, ws, hs):
            # the whole window lands inside the source: no bounds tests, no zero weights
            for k in range(n_win):
                qy = y + win[k, 0]
                qx = x + win[k, 1]
                iz = 1.0 / (h20 * qx + h21 * qy + h22)
                u = (h00 * qx + h01 * qy + h02) * iz
                v = (h10 * qx + h11 * qy + h12) * iz
                x0 = int(u)
                y0 = int(v)
                fx = u - x0
                fy = v - y0
                top = img[y0, x0] + fx * (img[y0, x0 + 1] - img[y0, x0])
                bot = img[y0 + 1, x0] + fx * (img[y0 + 1, x0 + 1] - img[y0 + 1, x0])
                val = top + fy * (bot - top)
                wv = wts[k] * val
                s1 += wv
                s2 += wv * val
                sr += wv * ref[qy, qx]
            return _ncc_cost(d.wsum[y, x], s1, s2, sr, mu_r, sd_r)
        sw = 0.0
        t1 = 0.0
        t2 = 0.0
        sw_all = 0.0
        for k in range(n_win):
            wt = wts[k]
            if wt == 0.0:
                continue
            sw_all += wt
            qy = y + win[k, 0]
            qx = x + win[k, 1]
            hz = h20 * qx + h21 * qy + h22
            if hz <= 1e-9:
                continue
            iz = 1.0 / hz
            v = _bilinear(img, hs, ws, (h00 * qx + h01 * qy + h02) * iz, (h10 * qx + h11 * qy + h12) * iz)
            if v < 0:
                continue
            rv = ref[qy, qx]
            sw += wt
            s1 += wt * v
            s2 += wt * v * v
            sr += wt * v * rv
            if partial:
                t1 += wt * rv
                t2 += wt * rv * rv
        if sw < PARTIAL_SHARE * sw_all:
            return UNSEEN
        if not partial and sw < MIN_SHARE * sw_all:
            return PARTLY
        if partial:
            mu_r = t1 / sw
            sd_r = np.sqrt(max(t2 / sw - mu_r * mu_r, 0.0))
        return _ncc_cost(sw, s1, s2, sr, mu_r, sd_r)

    return source_cost


_full_window_cost = _source_cost_kernel(False)
_partial_window_cost = _source_cost_kernel(True)


@njit(cache=True)
def best_k_mean(costs, best_k):
    """The mean of the ``best_k`` least of ``costs`` (sorted in place) that are below UNSEEN and within
    OCCLUSION_GAP of the least; INVALID if none is below UNSEEN."""
    n = costs.shape[0]
    for i in range(1, n):  # insertion sort: a handful of sources
        v = costs[i]
        j = i - 1
        while j >= 0 and costs[j] > v:
            costs[j + 1] = costs[j]
            j -= 1
        costs[j + 1] = v
    # sources the window falls outside of (or that are flat there) do not see the hypothesis: the mean is over
    # the best_k of those that do, however few (Gipuma's best-K among the valid views); a source far worse than
    # the best is taken as occluded there and left out too
    k = 0
    total = 0.0
    while k < best_k and k < n and costs[k] < UNSEEN and costs[k] <= costs[0] + OCCLUSION_GAP:
        total += costs[k]
        k += 1
    return total / k if k > 0 else INVALID


@njit(cache=True, fastmath=FAST)
def plane_cost(y, x, z, n0, n1, n2, d, c, scratch):
    """The cost of the plane (z, n) at reference pixel (x, y) under :class:`CostData` ``d`` and
    :class:`CostConfig` ``c``: mean of the best ``best_k`` source costs among the sources that see the whole
    window (or, if none does, most of it). ``scratch`` holds 2 × the sources; its second half keeps the
    photometric costs when ``c.geo`` is on (see :func:`photometric_of_last`)."""
    Kri = d.Kri
    n_src = d.A.shape[0]
    r0 = Kri[0, 0] * x + Kri[0, 1] * y + Kri[0, 2]
    r1 = Kri[1, 1] * y + Kri[1, 2]
    r2 = 1.0
    nr = n0 * r0 + n1 * r1 + n2 * r2
    scratch[n_src:] = UNSEEN
    if nr >= -1e-6 or z <= 0:
        return INVALID
    dist = -z * nr
    m0 = (n0 * Kri[0, 0]) / dist
    m1 = (n0 * Kri[0, 1] + n1 * Kri[1, 1]) / dist
    m2 = (n0 * Kri[0, 2] + n1 * Kri[1, 2] + n2) / dist
    mu_r = d.mean[y, x]
    sd_r = d.std[y, x]
    if sd_r <= 1e-5:
        return INVALID
    radius = c.radius
    seen = 0
    partly = 0
    for partial in (False, True):
        for s in range(n_src):
            if partial:
                cs = _partial_window_cost(s, y, x, m0, m1, m2, d, radius, mu_r, sd_r)
            else:
                cs = _full_window_cost(s, y, x, m0, m1, m2, d, radius, mu_r, sd_r)
            if c.geo:
                scratch[n_src + s] = cs
            if cs < UNSEEN:
                seen += 1
                if c.geo:
                    cs += c.lam * _reprojection_error(y, x, z, r0, r1, r2, s, d, c.max_err)
            elif cs == PARTLY:
                partly += 1
            scratch[s] = cs
        # no source sees the whole window: those that see most of it count, each over the part it sees
        if seen > 0 or partly == 0:
            break
    return best_k_mean(scratch[:n_src], c.best_k)


@njit(cache=True, inline="always")
def photometric_of_last(scratch, n_src, best_k):
    """The photometric cost of the plane :func:`plane_cost` judged last with ``geo``: the best-k mean of its
    per-source costs before the reprojection term (what the cost with ``geo`` off gives for that plane)."""
    return best_k_mean(scratch[n_src:2 * n_src], best_k)


@njit(cache=True, inline="always")
def _reprojection_error(y, x, z, r0, r1, r2, s, d, max_err):
    """Forward-backward reprojection error (pixels, capped at ``max_err``) of pixel (x, y) at depth z through
    source s's depth map (Schönberger et al. 2016, geometric consistency)."""
    Rr, tr, Ks, Ksi, Kr = d.Rr, d.tr, d.Ks, d.Ksi, d.Kr
    X0, X1, X2 = z * r0, z * r1, z * r2
    Y0 = Rr[s, 0, 0] * X0 + Rr[s, 0, 1] * X1 + Rr[s, 0, 2] * X2 + tr[s, 0]
    Y1 = Rr[s, 1, 0] * X0 + Rr[s, 1, 1] * X1 + Rr[s, 1, 2] * X2 + tr[s, 1]
    Y2 = Rr[s, 2, 0] * X0 + Rr[s, 2, 1] * X1 + Rr[s, 2, 2] * X2 + tr[s, 2]
    if Y2 <= 0:
        return max_err
    us = (Ks[s, 0, 0] * Y0 + Ks[s, 0, 1] * Y1) / Y2 + Ks[s, 0, 2]
    vs = Ks[s, 1, 1] * Y1 / Y2 + Ks[s, 1, 2]
    ui = int(np.floor(us + 0.5))
    vi = int(np.floor(vs + 0.5))
    if ui < 0 or vi < 0 or ui >= d.sizes[s, 0] or vi >= d.sizes[s, 1]:
        return max_err
    ds = d.src_depth[s, vi, ui]
    if not ds > 0:
        return max_err
    q0 = (Ksi[s, 0, 0] * us + Ksi[s, 0, 1] * vs + Ksi[s, 0, 2]) * ds
    q1 = (Ksi[s, 1, 1] * vs + Ksi[s, 1, 2]) * ds
    q2 = ds
    # back to the reference frame: X = Rᵀ (Y - t)
    a0, a1, a2 = q0 - tr[s, 0], q1 - tr[s, 1], q2 - tr[s, 2]
    Z0 = Rr[s, 0, 0] * a0 + Rr[s, 1, 0] * a1 + Rr[s, 2, 0] * a2
    Z1 = Rr[s, 0, 1] * a0 + Rr[s, 1, 1] * a1 + Rr[s, 2, 1] * a2
    Z2 = Rr[s, 0, 2] * a0 + Rr[s, 1, 2] * a1 + Rr[s, 2, 2] * a2
    if Z2 <= 0:
        return max_err
    px = (Kr[0, 0] * Z0 + Kr[0, 1] * Z1) / Z2 + Kr[0, 2]
    py = Kr[1, 1] * Z1 / Z2 + Kr[1, 2]
    e = np.sqrt((px - x) ** 2 + (py - y) ** 2)
    return min(e, max_err)
