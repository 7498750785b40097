"""The cost of a plane over a window, shared by two-view and multi-view PatchMatch: the plane-induced homography,
bilinear sampling and the bilateral-weighted NCC of a window (Numba kernels, inlined into their callers).

Homography. A plane nᵀX + d = 0 in the reference camera frame maps reference pixels to a source camera with
relative pose (R, t) by H = K_s (R - t nᵀ / d) K_r⁻¹ (Hartley & Zisserman, 2nd ed., 2004, §13.1). Multi-view
PatchMatch keeps it as H = A - b mᵀ with A = K_s R K_r⁻¹, b = K_s t and m = nᵀ K_r⁻¹ / d
(:func:`plane_homography`). A rectified pair is the one-source case: with R = I and the baseline along x, the plane
is a disparity plane d(x, y) = a x + b y + c and H maps (x, y) to (x - s d(x, y), y), s = +1 from the left view and
-1 from the right (:func:`rectified_homography`).

Cost. With bilateral weights w_q = exp(-|q - p|² / (2 σ_s²) - (I_q - I_p)² / (2 σ_c²)) over the window samples q of
pixel p (Yoon & Kweon's adaptive support weights, in Schönberger et al.'s COLMAP form, ECCV 2016), the cost of a
source J is 1 - NCC_w(I, J∘H), the weighted normalised cross-correlation of the reference window and the source
sampled bilinearly at H q (:func:`window_cost_kernel`). A window that lies inside the reference image and whose four
corners map inside the source (with a positive depth) lies inside the source entirely (H maps the square to the
convex quadrilateral of its corners' images): it takes a loop without bounds tests and with the weight sum
precomputed. Otherwise samples that leave the source are dropped: the cost is UNSEEN when less than PARTIAL_SHARE of
the window weight lands inside, PARTLY when less than MIN_SHARE does (the ``partial`` variant then correlates the
part the source sees, with the reference statistics of that part).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: the floating-point liberties of the hot cost kernels: reassociation and contraction, never "no NaN / inf"
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}
#: the share of the window weight that must land inside a source image for it to count
MIN_SHARE = 0.999
#: the share that lets a source count where no source sees the whole window
PARTIAL_SHARE = 0.5
UNSEEN = 1e30  # a source's cost where the window falls outside it or it is flat
PARTLY = 2e30  # UNSEEN, but PARTIAL_SHARE of the window lands in the source
#: px kept clear of a source's last column and row by the branch-free window test (rounding inside the window)
_EDGE = 1e-3


@njit(cache=True)
def bilateral_weights(ref, window, sigma_spatial, sigma_color, weights, wsum, mean, std):
    """Per pixel: the bilateral weights of its window samples (offsets ``window`` (n, 2) as (dy, dx); 0 outside
    the image) into ``weights`` (H, W, n), their sum, and the weighted mean and standard deviation of the
    reference values under them (all float32)."""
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


@njit(inline="always")
def plane_homography(A, b, s, m0, m1, m2):
    """The rows (h00 .. h22) of H = A_s - b_s mᵀ: source ``s``'s homography of the plane m = nᵀ K_r⁻¹ / d."""
    return (A[s, 0, 0] - b[s, 0] * m0, A[s, 0, 1] - b[s, 0] * m1, A[s, 0, 2] - b[s, 0] * m2,
            A[s, 1, 0] - b[s, 1] * m0, A[s, 1, 1] - b[s, 1] * m1, A[s, 1, 2] - b[s, 1] * m2,
            A[s, 2, 0] - b[s, 2] * m0, A[s, 2, 1] - b[s, 2] * m1, A[s, 2, 2] - b[s, 2] * m2)


@njit(inline="always")
def rectified_homography(a, b, c, sign):
    """The rows (h00 .. h22) of the rectified pair's homography of the disparity plane d = a x + b y + c:
    (x, y) -> (x - sign d, y), i.e. [[1 - sign a, -sign b, -sign c], [0, 1, 0], [0, 0, 1]]."""
    return (1.0 - sign * a, -sign * b, -sign * c, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@njit(inline="always")
def rectified_row(hm, yy):
    """(k, off): on row ``yy`` the rectified homography ``hm`` maps x to k x + off, both float32 (the two-view
    kernels' row loop)."""
    return np.float32(hm[0]), np.float32(hm[1] * yy + hm[2])


@njit(inline="always")
def clamped_column(k, off, xx, wmax, w):
    """The match k xx + off of column ``xx`` clamped to [0, wmax]: its left column x0, right column x1 (clamped to
    w - 1) and the fraction f between them (float32; the two-view border rule: samples beyond the edge repeat it)."""
    xm = min(max(k * np.float32(xx) + off, np.float32(0.0)), wmax)
    x0 = np.int64(xm)
    return x0, min(x0 + 1, w - 1), xm - np.float32(x0)


@njit(inline="always")
def bilinear(img, hs, ws, u, v):
    """``img`` sampled bilinearly at (u, v); -1 where the 2 x 2 neighbourhood leaves the ``ws`` x ``hs`` image."""
    x0 = int(np.floor(u))
    y0 = int(np.floor(v))
    fx = u - x0
    fy = v - y0
    if x0 < 0 or y0 < 0 or x0 + 1 >= ws or y0 + 1 >= hs:
        return -1.0
    return ((1 - fy) * ((1 - fx) * img[y0, x0] + fx * img[y0, x0 + 1])
            + fy * ((1 - fx) * img[y0 + 1, x0] + fx * img[y0 + 1, x0 + 1]))


@njit(inline="always")
def _inside(hm, qx, qy, ws, hs):
    h00, h01, h02, h10, h11, h12, h20, h21, h22 = hm
    hz = h20 * qx + h21 * qy + h22
    if hz <= 1e-9:
        return False
    u = (h00 * qx + h01 * qy + h02) / hz
    v = (h10 * qx + h11 * qy + h12) / hz
    return 0.0 <= u < ws - 1 - _EDGE and 0.0 <= v < hs - 1 - _EDGE


@njit(inline="always")
def ncc_cost(sw, s1, s2, sr, mu_r, sd_r):
    """1 - the weighted NCC from the sums (weight, source, source², source x reference) and the reference's
    weighted mean and standard deviation; UNSEEN where either side is flat."""
    ms = s1 / sw
    var_s = s2 / sw - ms * ms
    if var_s <= 1e-10 or sd_r <= 1e-5:
        return UNSEEN
    ncc = (sr / sw - mu_r * ms) / (sd_r * np.sqrt(var_s))
    return 1.0 - min(max(ncc, -1.0), 1.0)


def window_cost_kernel(partial: bool):
    """The window cost of one source, compiled with ``partial`` fixed (the full-window variant, the hot one,
    without the reference sums the partial one needs). Its arguments: the source ``img`` (its ``hs`` x ``ws``
    part is the image), the reference ``ref``, the pixel's weights ``wts`` and their sum ``wsum``, the window
    offsets ``win`` (n, 2) as (dy, dx) within ``radius``, the homography rows ``hm``, the pixel (x, y) and the
    reference's weighted mean ``mu_r`` and deviation ``sd_r``. The floating-point flags are the caller's."""

    @njit(inline="always")
    def window_cost(img, hs, ws, ref, wts, wsum, win, hm, y, x, radius, mu_r, sd_r):
        """1 - weighted NCC of the source under ``hm``; UNSEEN where less than MIN_SHARE of the window weight lands
        in the source (PARTLY if PARTIAL_SHARE does) or a side is flat. ``partial``: PARTIAL_SHARE is enough,
        with the reference statistics of the part the source sees."""
        h00, h01, h02, h10, h11, h12, h20, h21, h22 = hm
        n_win = win.shape[0]
        s1 = 0.0
        s2 = 0.0
        sr = 0.0
        hr, wr = ref.shape
        if not partial and radius <= y < hr - radius and radius <= x < wr - radius and \
                _inside(hm, x - radius, y - radius, ws, hs) and _inside(hm, x + radius, y - radius, ws, hs) and \
                _inside(hm, x - radius, y + radius, ws, hs) and _inside(hm, x + radius, y + radius, ws, hs):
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
            return ncc_cost(wsum, s1, s2, sr, mu_r, sd_r)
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
            v = bilinear(img, hs, ws, (h00 * qx + h01 * qy + h02) * iz, (h10 * qx + h11 * qy + h12) * iz)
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
        return ncc_cost(sw, s1, s2, sr, mu_r, sd_r)

    return window_cost


full_window_cost = window_cost_kernel(False)
partial_window_cost = window_cost_kernel(True)


@njit(inline="always")
def rectified_ncc_cost(ref, oth, wts, wsum, mean, std, win, radius, y, x, a, b, c, sign, invalid):
    """The cost of the disparity plane (a, b, c) at pixel (x, y) of the gray view ``ref`` against the other view
    ``oth`` of a rectified pair (same size): the one-source case of multi-view PatchMatch's cost, 1 - weighted NCC
    under :func:`rectified_homography` (the part of the window the other view sees where it does not see all of
    it); ``invalid`` where the reference window is flat or the other view sees too little of it."""
    sd_r = std[y, x]
    if sd_r <= 1e-5:
        return invalid
    hm = rectified_homography(a, b, c, sign)
    h, w = ref.shape
    cs = full_window_cost(oth, h, w, ref, wts, wsum, win, hm, y, x, radius, mean[y, x], sd_r)
    if cs == PARTLY:
        cs = partial_window_cost(oth, h, w, ref, wts, wsum, win, hm, y, x, radius, mean[y, x], sd_r)
    return cs if cs < UNSEEN else invalid
