"""Numba kernels of multi-view PatchMatch (see mvs/patchmatch.py for the method and its references).

Per reference pixel p the state is a plane: z-depth ``z`` and unit normal ``n`` (reference frame, facing the
camera). For source s with relative pose (R_s, t_s) the plane maps a reference pixel q to ``H_s q`` with
``H_s = A_s - b_s mᵀ``, ``A_s = K_s R_s K_r⁻¹``, ``b_s = K_s t_s``, ``m = nᵀ K_r⁻¹ / d`` and ``d = -z nᵀK_r⁻¹p``
(mvs/homography.py). The cost of a source is 1 - NCC with bilateral weights over a window sampled every
``step`` pixels; the pixel's cost is the mean of the best ``k`` costs of the sources that see the whole window
(MIN_SHARE of its weight), leaving out those more than OCCLUSION_GAP worse than the best. Where no source does
(near the border of the views that see the pixel), the sources that see at least PARTIAL_SHARE of it count
instead, each with the NCC over the part it sees.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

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


@njit(cache=True, inline="always")
def _rand(seed, y, x, k):
    """A uniform number in [0, 1) from a counter (splitmix64): the same inputs give the same number."""
    z = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(y) * np.uint64(0xBF58476D1CE4E5B9) \
        + np.uint64(x) * np.uint64(0x94D049BB133111EB) + np.uint64(k) * np.uint64(0x2545F4914F6CDD1D)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) / 9007199254740992.0


@njit(cache=True)
def bilateral_weights(ref, radius, step, sigma_spatial, sigma_color, weights, mean, std):
    """Per pixel: the bilateral weights of its window samples (0 outside the image), and the weighted mean and
    standard deviation of the reference values under them."""
    h, w = ref.shape
    for y in range(h):
        for x in range(w):
            c = ref[y, x]
            k = 0
            sw = 0.0
            s1 = 0.0
            s2 = 0.0
            for dy in range(-radius, radius + 1, step):
                for dx in range(-radius, radius + 1, step):
                    yy, xx = y + dy, x + dx
                    wt = 0.0
                    if 0 <= yy < h and 0 <= xx < w:
                        v = ref[yy, xx]
                        wt = np.exp(-(dx * dx + dy * dy) / (2 * sigma_spatial ** 2)
                                    - (v - c) ** 2 / (2 * sigma_color ** 2))
                        sw += wt
                        s1 += wt * v
                        s2 += wt * v * v
                    weights[y, x, k] = wt
                    k += 1
            m = s1 / sw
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


def _source_cost_kernel(partial: bool):
    """The per-source cost, compiled with ``partial`` fixed (the full-window variant, the hot one, without the
    reference sums the partial one needs)."""

    @njit(inline="always")
    def source_cost(s, y, x, m0, m1, m2, ref, weights, mu_r, sd_r, A, b, srcs, sizes, radius, step):
        """1 - weighted NCC of source s under the plane (m0, m1, m2); UNSEEN where less than MIN_SHARE of the
        window weight lands in the source (PARTLY if PARTIAL_SHARE does) or a side is flat. ``partial``:
        PARTIAL_SHARE is enough, with the reference statistics of the part the source sees."""
        hs, ws = sizes[s, 1], sizes[s, 0]
        sw = 0.0
        s1 = 0.0
        s2 = 0.0
        sr = 0.0
        t1 = 0.0
        t2 = 0.0
        sw_all = 0.0
        # the plane's homography H = A - b m^T (rows h0, h1, h2), applied to each window pixel
        h00, h01, h02 = A[s, 0, 0] - b[s, 0] * m0, A[s, 0, 1] - b[s, 0] * m1, A[s, 0, 2] - b[s, 0] * m2
        h10, h11, h12 = A[s, 1, 0] - b[s, 1] * m0, A[s, 1, 1] - b[s, 1] * m1, A[s, 1, 2] - b[s, 1] * m2
        h20, h21, h22 = A[s, 2, 0] - b[s, 2] * m0, A[s, 2, 1] - b[s, 2] * m1, A[s, 2, 2] - b[s, 2] * m2
        k = 0
        for dy in range(-radius, radius + 1, step):
            qy = y + dy
            cx, cy, cz = h01 * qy + h02, h11 * qy + h12, h21 * qy + h22
            for dx in range(-radius, radius + 1, step):
                wt = weights[y, x, k]
                k += 1
                if wt == 0.0:
                    continue
                sw_all += wt
                qx = x + dx
                hz = h20 * qx + cz
                if hz <= 1e-9:
                    continue
                iz = 1.0 / hz
                v = _bilinear(srcs[s], hs, ws, (h00 * qx + cx) * iz, (h10 * qx + cy) * iz)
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
        ms = s1 / sw
        var_s = s2 / sw - ms * ms
        if var_s <= 1e-10 or sd_r <= 1e-5:
            return UNSEEN
        ncc = (sr / sw - mu_r * ms) / (sd_r * np.sqrt(var_s))
        return 1.0 - min(max(ncc, -1.0), 1.0)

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
def plane_cost(y, x, z, n0, n1, n2, ref, weights, mean, std, Kri, A, b, srcs, sizes, radius, step, best_k,
               geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err, scratch):
    """The cost of the plane (z, n) at reference pixel (x, y): mean of the best ``best_k`` source costs among
    the sources that see the whole window (or, if none does, most of it)."""
    n_src = A.shape[0]
    r0 = Kri[0, 0] * x + Kri[0, 1] * y + Kri[0, 2]
    r1 = Kri[1, 1] * y + Kri[1, 2]
    r2 = 1.0
    nr = n0 * r0 + n1 * r1 + n2 * r2
    if nr >= -1e-6 or z <= 0:
        return INVALID
    d = -z * nr
    m0 = (n0 * Kri[0, 0]) / d
    m1 = (n0 * Kri[0, 1] + n1 * Kri[1, 1]) / d
    m2 = (n0 * Kri[0, 2] + n1 * Kri[1, 2] + n2) / d
    mu_r = mean[y, x]
    sd_r = std[y, x]
    if sd_r <= 1e-5:
        return INVALID
    seen = 0
    partly = 0
    for partial in (False, True):
        for s in range(n_src):
            if partial:
                c = _partial_window_cost(s, y, x, m0, m1, m2, ref, weights, mu_r, sd_r, A, b, srcs, sizes,
                                         radius, step)
            else:
                c = _full_window_cost(s, y, x, m0, m1, m2, ref, weights, mu_r, sd_r, A, b, srcs, sizes, radius,
                                      step)
            if c < UNSEEN:
                seen += 1
                if geo:
                    c += lam * _reprojection_error(y, x, z, r0, r1, r2, s, src_depth, sizes, Rr, tr, Ks, Ksi, Kr,
                                                   max_err)
            elif c == PARTLY:
                partly += 1
            scratch[s] = c
        # no source sees the whole window: those that see most of it count, each over the part it sees
        if seen > 0 or partly == 0:
            break
    return best_k_mean(scratch, best_k)


@njit(cache=True, inline="always")
def _reprojection_error(y, x, z, r0, r1, r2, s, src_depth, sizes, Rr, tr, Ks, Ksi, Kr, max_err):
    """Forward-backward reprojection error (pixels, capped at ``max_err``) of pixel (x, y) at depth z through
    source s's depth map (Schönberger et al. 2016, geometric consistency)."""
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
    if ui < 0 or vi < 0 or ui >= sizes[s, 0] or vi >= sizes[s, 1]:
        return max_err
    ds = src_depth[s, vi, ui]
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


@njit(cache=True, inline="always")
def _plane_along_ray(z, n0, n1, n2, x, y, xx, yy, Kri):
    """The z-depth at pixel (xx, yy) of the plane with z-depth z and normal n at pixel (x, y); -1 if the ray
    misses it."""
    r0 = Kri[0, 0] * x + Kri[0, 1] * y + Kri[0, 2]
    r1 = Kri[1, 1] * y + Kri[1, 2]
    dist = -z * (n0 * r0 + n1 * r1 + n2)
    q0 = Kri[0, 0] * xx + Kri[0, 1] * yy + Kri[0, 2]
    q1 = Kri[1, 1] * yy + Kri[1, 2]
    nq = n0 * q0 + n1 * q1 + n2
    if nq >= -1e-6:
        return -1.0
    return -dist / nq


@njit(cache=True, inline="always")
def _store(depth, normal, cost, y, x, z, n0, n1, n2, c):
    depth[y, x] = z
    normal[y, x, 0] = n0
    normal[y, x, 1] = n1
    normal[y, x, 2] = n2
    cost[y, x] = c


@njit(cache=True, inline="always")
def _random_normal(seed, y, x, k, r0, r1, r2):
    """A random unit normal facing the camera along the ray (r0, r1, r2) (at most ~80 degrees off it)."""
    for attempt in range(16):
        u = 2.0 * _rand(seed, y, x, k + 3 * attempt) - 1.0
        phi = 2.0 * np.pi * _rand(seed, y, x, k + 3 * attempt + 1)
        s = np.sqrt(1 - u * u)
        n0, n1, n2 = s * np.cos(phi), s * np.sin(phi), u
        nr = (n0 * r0 + n1 * r1 + n2 * r2) / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if nr > 0:
            n0, n1, n2, nr = -n0, -n1, -n2, -nr
        if nr < -0.17:
            return n0, n1, n2
    return 0.0, 0.0, -1.0


@njit(parallel=True, cache=True)
def initialise(seed, inv_near, inv_far, Kri, depth, normal):
    """Random planes: inverse depth uniform in [1/far, 1/near], normals facing the camera."""
    h, w = depth.shape
    for y in prange(h):
        for x in range(w):
            r0 = Kri[0, 0] * x + Kri[0, 1] * y + Kri[0, 2]
            r1 = Kri[1, 1] * y + Kri[1, 2]
            inv = inv_far + (inv_near - inv_far) * _rand(seed, y, x, 0)
            depth[y, x] = 1.0 / inv
            n0, n1, n2 = _random_normal(seed, y, x, 1, r0, r1, 1.0)
            normal[y, x, 0] = n0
            normal[y, x, 1] = n1
            normal[y, x, 2] = n2


@njit(parallel=True, cache=True)
def initial_costs(depth, normal, cost, ref, weights, mean, std, Kri, A, b, srcs, sizes, radius, step, best_k,
                  geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err):
    h, w = depth.shape
    for y in prange(h):
        scratch = np.empty(A.shape[0])
        for x in range(w):
            cost[y, x] = plane_cost(y, x, depth[y, x], normal[y, x, 0], normal[y, x, 1], normal[y, x, 2], ref,
                                    weights, mean, std, Kri, A, b, srcs, sizes, radius, step, best_k, geo,
                                    src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err, scratch)


@njit(parallel=True, cache=True)
def red_black_pass(colour, iteration, seed, inv_near, inv_far, perturb, depth, normal, cost, ref, weights, mean,
                   std, Kri, A, b, srcs, sizes, radius, step, best_k, geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam,
                   max_err, offsets):
    """Update the pixels of one checkerboard colour ((x + y) % 2 == colour): try the planes of the neighbours at
    ``offsets`` (all of the other colour, so none changes during the pass), then random perturbations of the
    best plane (relative size ``perturb``) and one fresh random plane; keep the cheapest."""
    h, w = depth.shape
    for y in prange(h):
        scratch = np.empty(A.shape[0])
        for x in range((y + colour) % 2, w, 2):
            r0 = Kri[0, 0] * x + Kri[0, 1] * y + Kri[0, 2]
            r1 = Kri[1, 1] * y + Kri[1, 2]
            bz = depth[y, x]
            b0, b1, b2 = normal[y, x, 0], normal[y, x, 1], normal[y, x, 2]
            bc = cost[y, x]
            for o in range(offsets.shape[0]):
                yy = y + offsets[o, 0]
                xx = x + offsets[o, 1]
                if yy < 0 or yy >= h or xx < 0 or xx >= w:
                    continue
                n0, n1, n2 = normal[yy, xx, 0], normal[yy, xx, 1], normal[yy, xx, 2]
                z = _plane_along_ray(depth[yy, xx], n0, n1, n2, xx, yy, x, y, Kri)  # along this pixel's ray
                if z <= 0:
                    continue
                if abs(z - bz) <= 1e-7 * bz and n0 == b0 and n1 == b1 and n2 == b2:
                    continue  # the plane this pixel already holds (common once neighbours agree)
                c = plane_cost(y, x, z, n0, n1, n2, ref, weights, mean, std, Kri, A, b, srcs, sizes, radius,
                               step, best_k, geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err, scratch)
                if c < bc:
                    bc, bz, b0, b1, b2 = c, z, n0, n1, n2
            key = 16 + 64 * iteration + 32 * colour
            span = (inv_near - inv_far) * perturb
            for trial in range(4):
                z, n0, n1, n2 = bz, b0, b1, b2
                if trial == 0:  # a fresh random plane
                    z = 1.0 / (inv_far + (inv_near - inv_far) * _rand(seed, y, x, key))
                    n0, n1, n2 = _random_normal(seed, y, x, key + 1, r0, r1, 1.0)
                if trial == 1 or trial == 3:  # perturb the depth (in inverse depth)
                    inv = 1.0 / bz + span * (2 * _rand(seed, y, x, key + 60 + trial) - 1)
                    inv = min(max(inv, inv_far), inv_near)
                    z = 1.0 / inv
                if trial == 2 or trial == 3:  # perturb the normal
                    p0, p1, p2 = _random_normal(seed, y, x, key + 70 + 8 * trial, r0, r1, 1.0)
                    n0, n1, n2 = b0 + perturb * p0, b1 + perturb * p1, b2 + perturb * p2
                    norm = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
                    n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
                c = plane_cost(y, x, z, n0, n1, n2, ref, weights, mean, std, Kri, A, b, srcs, sizes, radius, step,
                               best_k, geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err, scratch)
                if c < bc:
                    bc, bz, b0, b1, b2 = c, z, n0, n1, n2
            _store(depth, normal, cost, y, x, bz, b0, b1, b2, bc)


@njit(cache=True)
def shifted_cost(y, x, z, n0, n1, n2, shifts, ref, weights, mean, std, Kri, A, b, srcs, sizes, radius, step, best_k,
                 geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err, scratch):
    """The least cost of the plane (z, n) of pixel (x, y) over the windows centred at (x, y) + ``shifts`` (each
    still holding the pixel): a shiftable window (Bobick & Intille, IJCV 1999) lets a pixel beside a crease or
    an occluding edge be judged on the side of its window that lies on its own surface."""
    h, w = ref.shape
    best = INVALID
    for o in range(shifts.shape[0]):
        yy = y + shifts[o, 0]
        xx = x + shifts[o, 1]
        if yy < 0 or yy >= h or xx < 0 or xx >= w:
            continue
        zq = z if yy == y and xx == x else _plane_along_ray(z, n0, n1, n2, x, y, xx, yy, Kri)
        if zq <= 0:
            continue
        c = plane_cost(yy, xx, zq, n0, n1, n2, ref, weights, mean, std, Kri, A, b, srcs, sizes, radius, step,
                       best_k, geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err, scratch)
        best = min(best, c)
    return best


@njit(parallel=True, cache=True)
def shifted_window_pass(depth0, normal0, depth, normal, cost, moved, shifts, agree, ref, weights, mean, std, Kri, A,
                        b, srcs, sizes, radius, step, best_k, geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err,
                        offsets):
    """Every pixel where the planes of its neighbours at ``offsets`` (read from ``depth0``/``normal0``) disagree
    with its own (some predicts its depth more than ``agree`` relative away) keeps, of its own plane and theirs,
    the one with the least :func:`shifted_cost`, and is flagged in ``moved``; elsewhere the plane stays."""
    h, w = depth0.shape
    n_off = offsets.shape[0]
    for y in prange(h):
        scratch = np.empty(A.shape[0])
        cand = np.empty(n_off)
        for x in range(w):
            bz = depth0[y, x]
            b0, b1, b2 = normal0[y, x, 0], normal0[y, x, 1], normal0[y, x, 2]
            _store(depth, normal, cost, y, x, bz, b0, b1, b2, cost[y, x])
            moved[y, x] = 0
            spread = 0.0
            for o in range(n_off):
                yy = y + offsets[o, 0]
                xx = x + offsets[o, 1]
                cand[o] = -1.0
                if yy < 0 or yy >= h or xx < 0 or xx >= w:
                    continue
                z = _plane_along_ray(depth0[yy, xx], normal0[yy, xx, 0], normal0[yy, xx, 1], normal0[yy, xx, 2],
                                     xx, yy, x, y, Kri)
                cand[o] = z
                spread = max(spread, abs(z - bz) / bz) if z > 0 else 1.0
            if spread <= agree:
                continue
            moved[y, x] = 1
            bc = shifted_cost(y, x, bz, b0, b1, b2, shifts, ref, weights, mean, std, Kri, A, b, srcs, sizes,
                              radius, step, best_k, geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err, scratch)
            for o in range(n_off):
                z = cand[o]
                if z <= 0:
                    continue
                yy = y + offsets[o, 0]
                xx = x + offsets[o, 1]
                n0, n1, n2 = normal0[yy, xx, 0], normal0[yy, xx, 1], normal0[yy, xx, 2]
                c = shifted_cost(y, x, z, n0, n1, n2, shifts, ref, weights, mean, std, Kri, A, b, srcs, sizes,
                                 radius, step, best_k, geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err, scratch)
                if c < bc:
                    bc, bz, b0, b1, b2 = c, z, n0, n1, n2
            _store(depth, normal, cost, y, x, bz, b0, b1, b2, bc)


@njit(parallel=True, cache=True)
def final_costs(depth, normal, cost, moved, shifts, ref, weights, mean, std, Kri, A, b, srcs, sizes, radius, step,
                best_k, geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam, max_err):
    """Every pixel's cost under its plane: :func:`shifted_cost` where ``moved``, the centred window elsewhere."""
    h, w = depth.shape
    centre = shifts[:1]
    for y in prange(h):
        scratch = np.empty(A.shape[0])
        for x in range(w):
            cost[y, x] = shifted_cost(y, x, depth[y, x], normal[y, x, 0], normal[y, x, 1], normal[y, x, 2],
                                      shifts if moved[y, x] else centre, ref, weights, mean, std, Kri, A, b, srcs,
                                      sizes, radius, step, best_k, geo, src_depth, Rr, tr, Ks, Ksi, Kr, lam,
                                      max_err, scratch)
