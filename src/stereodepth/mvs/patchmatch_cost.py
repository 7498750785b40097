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

The homography, the bilinear sampling and the window's NCC (with its branch-free path for a window that lands
inside the source) are :mod:`stereodepth.cost.plane_window`'s, shared with two-view PatchMatch (a rectified pair
is the one-source case); this module adds the best-k mean over the sources and geometric consistency.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..cost.plane_window import (FAST, MIN_SHARE, PARTIAL_SHARE, PARTLY, UNSEEN, bilateral_weights,
                                 full_window_cost, partial_window_cost, plane_homography)

__all__ = ["CostConfig", "CostData", "FAST", "INVALID", "MIN_SHARE", "OCCLUSION_GAP", "PARTIAL_SHARE", "PARTLY",
           "UNSEEN", "best_k_mean", "bilateral_weights", "photometric_of_last", "plane_cost"]

INVALID = 2.0
#: a source whose cost exceeds the best source's by more than this is taken as occluded and left out of the
#: best-k mean (temple ring: 95.8 -> 97.3 % of fused points in all silhouettes; benchmarks/RESULTS.md)
OCCLUSION_GAP = 0.3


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
            hm = plane_homography(d.A, d.b, s, m0, m1, m2)
            hs, ws = d.sizes[s, 1], d.sizes[s, 0]
            if partial:
                cs = partial_window_cost(d.srcs[s], hs, ws, d.ref, d.weights[y, x], d.wsum[y, x], d.window, hm, y,
                                         x, radius, mu_r, sd_r)
            else:
                cs = full_window_cost(d.srcs[s], hs, ws, d.ref, d.weights[y, x], d.wsum[y, x], d.window, hm, y, x,
                                      radius, mu_r, sd_r)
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
