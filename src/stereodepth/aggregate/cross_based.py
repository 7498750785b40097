"""Cross-based cost aggregation (Zhang, Lu & Lafruit, "Cross-based local stereo matching using orthogonal integral
images", IEEE TCSVT 2009; the CBCA step of MC-CNN, Zbontar & LeCun 2016).

Every pixel p gets an upright cross: four arms that extend from p while the next pixel q keeps a colour close to
p's, ``max_c |I_c(q) - I_c(p)| < tau``, and the arm is shorter than ``max_arm`` pixels. The support of p is the union
of the horizontal arms of the pixels on p's vertical arm. For disparity d the left support of p and the right
support of p - d are intersected by taking, arm by arm, the shorter of the two (as in MC-CNN). The aggregated cost
is the mean of the costs over the support,

    C'(p, d) = sum_{q in U_d(p)} C(q, d) / |U_d(p)|,

computed in O(N D) per pass with 1-D integral images: first along each pixel's horizontal arm, then along the
vertical arm of the horizontal sums. ``iterations`` passes are run, alternating horizontal-first and
vertical-first (the second pass swaps the roles of the arms), each pass starting from the previous result.
Defaults follow Zhang et al.: tau = 20 on the 8-bit scale, max_arm = 17, 2 iterations. Pixels whose right partner
p - d leaves the image keep ``invalid_cost``; an arm of the right image never leaves it, so no support pixel of a
valid entry lacks a match.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..cost.out_of_view import fill_out_of_view, in_view
from ..cost.volume import CostVolume, check_budget
from ..images import as_channels
from .valid_support import check_guide, check_positive, check_volume, restore_invalid


@njit(cache=True, parallel=True)
def cross_arms(image, tau, max_arm):
    """(H, W, 4) int32 arm lengths (left, right, up, down) of every pixel of an (H, W, C) float32 image."""
    h, w, nch = image.shape
    arms = np.zeros((h, w, 4), np.int32)
    for y in prange(h):
        for x in range(w):
            for a in range(4):
                dy = 0 if a < 2 else (-1 if a == 2 else 1)
                dx = (-1 if a == 0 else 1) if a < 2 else 0
                n = 0
                while n < max_arm:
                    yy, xx = y + (n + 1) * dy, x + (n + 1) * dx
                    if yy < 0 or yy >= h or xx < 0 or xx >= w:
                        break
                    diff = 0.0
                    for c in range(nch):
                        diff = max(diff, abs(image[yy, xx, c] - image[y, x, c]))
                    if diff >= tau:
                        break
                    n += 1
                arms[y, x, a] = n
    return arms


# The horizontal and vertical passes are mirror images (prefix sums along x or y, arms 0/1 or 2/3). They stay two
# kernels: the disparity shift x - d runs along x in both, so one kernel over "lines" would need the line and the
# position swapped through a flag inside the innermost loops, and each pass parallelises over its own lines.
@njit(cache=True, parallel=True)
def _pass_horizontal(cost, count, arms_l, arms_r, d_min, out_sum, out_count):
    # sums along each pixel's horizontal arm (combined with its partner's), for every disparity
    h, w, n = cost.shape
    for y in prange(h):
        pre = np.zeros((w + 1, n), np.float64)
        pre_c = np.zeros((w + 1, n), np.float64)
        for x in range(w):
            for i in range(n):
                pre[x + 1, i] = pre[x, i] + cost[y, x, i] * count[y, x, i]
                pre_c[x + 1, i] = pre_c[x, i] + count[y, x, i]
        for x in range(w):
            i_lo, i_hi = in_view(x, w, d_min, n)  # the other slices: 0, written by _arm_sums
            for i in range(i_lo, i_hi):
                xr = x - d_min - i
                lo = x - min(arms_l[y, x, 0], arms_r[y, xr, 0])
                hi = x + min(arms_l[y, x, 1], arms_r[y, xr, 1])
                out_sum[y, x, i] = pre[hi + 1, i] - pre[lo, i]
                out_count[y, x, i] = pre_c[hi + 1, i] - pre_c[lo, i]


@njit(cache=True, parallel=True)
def _pass_vertical(cost, count, arms_l, arms_r, d_min, out_sum, out_count):
    # the mirror of _pass_horizontal along y (why two kernels: the comment above _pass_horizontal)
    h, w, n = cost.shape
    for x in prange(w):
        pre = np.zeros((h + 1, n), np.float64)
        pre_c = np.zeros((h + 1, n), np.float64)
        for y in range(h):
            for i in range(n):
                pre[y + 1, i] = pre[y, i] + cost[y, x, i] * count[y, x, i]
                pre_c[y + 1, i] = pre_c[y, i] + count[y, x, i]
        i_lo, i_hi = in_view(x, w, d_min, n)
        for y in range(h):
            for i in range(i_lo, i_hi):
                xr = x - d_min - i
                lo = y - min(arms_l[y, x, 2], arms_r[y, xr, 2])
                hi = y + min(arms_l[y, x, 3], arms_r[y, xr, 3])
                out_sum[y, x, i] = pre[hi + 1, i] - pre[lo, i]
                out_count[y, x, i] = pre_c[hi + 1, i] - pre_c[lo, i]


def _arm_sums(pass_fn, cost, count, arms_l, arms_r, d_min, out_sum, out_count) -> None:
    # one pass over the cells in view; the cells out of view have no support: sum and count 0
    pass_fn(cost, count, arms_l, arms_r, d_min, out_sum, out_count)
    fill_out_of_view(out_sum, d_min, 0.0)
    fill_out_of_view(out_count, d_min, 0.0)


def cross_based(volume: CostVolume, left: np.ndarray, right: np.ndarray, *, tau: float = 20.0, max_arm: int = 17,
                iterations: int = 2) -> CostVolume:
    """Cross-based aggregation of Zhang et al. 2009 (see the module docstring).

    Parameters:
        volume: the (H, W, D) matching-cost volume (lower = better); not modified.
        left: the reference image, the guide whose colours shape the support.
        right: the right image, for the weights of the matched window (p - d).
        tau: an arm stops before a pixel whose largest channel difference from p reaches ``tau``, 8-bit levels.
            Default 20.
        max_arm: the longest arm, px. Default 17.
        iterations: passes of the horizontal-then-vertical integration. Default 2.

    Returns:
        float32 :class:`~stereodepth.cost.CostVolume` of the same shape and ``d_min``.

    Raises:
        InvalidInputError: a parameter out of its range, or a guide that does not match the volume.

    References:
        K. Zhang, J. Lu and G. Lafruit, "Cross-based local stereo matching using orthogonal integral images", IEEE
        TCSVT 19(7), 2009.

    Example:
        >>> import numpy as np
        >>> from stereodepth.cost.volume import CostVolume
        >>> img = np.zeros((10, 12), np.float32); img[:, 6:] = 200       # two regions, an edge at x = 6
        >>> cost = np.zeros((10, 12, 1), np.float32); cost[:, :6] = 4.0; cost[3, 2] = 40.0
        >>> out = cross_based(CostVolume(cost, 0, 50.0), img, img, iterations=1).data[:, :, 0]
        >>> round(float(out[3, 2]), 4), float(out[3, 8])     # the extra 36 spread over the 6 x 10 region
        (4.6, 0.0)
    """
    check_volume(volume)
    gl = as_channels(check_guide(left, volume))
    gr = as_channels(check_guide(right, volume, "right image"))
    tau = check_positive("tau", tau)
    max_arm = check_positive("max_arm", max_arm, integer=True)
    iterations = check_positive("iterations", iterations, integer=True)
    h, w, n = volume.shape
    check_budget(h, w, n, 8, 5.0, what="cross-based aggregation")
    arms_l = cross_arms(gl, np.float32(tau), max_arm)
    arms_r = cross_arms(gr, np.float32(tau), max_arm)
    cost = np.ascontiguousarray(volume.data, dtype=np.float64)
    ones = np.ones((h, w, n), np.float64)
    s1, c1 = np.empty_like(cost), np.empty_like(cost)
    s2, c2 = np.empty_like(cost), np.empty_like(cost)
    for it in range(iterations):
        first, second = (_pass_horizontal, _pass_vertical) if it % 2 == 0 else (_pass_vertical, _pass_horizontal)
        _arm_sums(first, cost, ones, arms_l, arms_r, volume.d_min, s1, c1)
        with np.errstate(divide="ignore", invalid="ignore"):
            mean1 = np.where(c1 > 0, s1 / np.maximum(c1, 1.0), 0.0)
        _arm_sums(second, mean1, c1, arms_l, arms_r, volume.d_min, s2, c2)
        with np.errstate(divide="ignore", invalid="ignore"):
            cost = np.where(c2 > 0, s2 / np.maximum(c2, 1.0), cost)
    return restore_invalid(cost.astype(np.float32), volume)
