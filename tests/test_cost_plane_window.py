"""The shared plane cost (cost/plane_window.py): the rectified homography is the disparity plane, and two-view
PatchMatch's NCC cost of a plane is multi-view PatchMatch's cost of the one-source scene of the rectified pair."""

import numpy as np
import pytest
from scenes import render, texture

from stereodepth.cost import plane_window as pw
from stereodepth.geometry.camera import Camera
from stereodepth.mvs.homography import plane_homography
from stereodepth.mvs.patchmatch_cost import CostConfig, CostData, plane_cost
from stereodepth.mvs.scene import View
from stereodepth.optimize import patchmatch_kernels as kernels
from stereodepth.optimize.patchmatch_stereo import plane_views, weight_table

F, B, CX, CY = 100.0, 1.0, 40.0, 28.0  # the rectified pair's cameras: focal, baseline, principal point
K = np.array([[F, 0, CX], [0, F, CY], [0, 0, 1.0]])


def _cameras():
    """Left at the origin, right one baseline along x (x ~ K [R | t] X, world = left camera)."""
    blank = np.zeros((56, 88), np.uint8)
    left = View("left", Camera(K, size=(88, 56)), np.eye(3), np.zeros(3), pixels=blank)
    right = View("right", Camera(K, size=(88, 56)), np.eye(3), np.array([-B, 0.0, 0.0]), pixels=blank)
    return left, right


def _plane(a, b, c):
    """The 3-D plane nᵀX + dist = 0 (left frame) whose disparity is d = a x + b y + c (d = F B / z)."""
    v = np.array([a, b, (c + a * CX + b * CY) / F])
    dist = B / np.linalg.norm(v)
    return -v * dist / B, dist


def test_rectified_homography_is_the_disparity_plane():
    a, b, c = 0.06, -0.04, 9.0
    hm = np.array(pw.rectified_homography(a, b, c, 1.0)).reshape(3, 3)
    n, dist = _plane(a, b, c)
    left, right = _cameras()
    assert np.allclose(plane_homography(left, right, n, dist), hm, atol=1e-12)
    x, y = 17.0, 33.0
    u, v, s = hm @ [x, y, 1.0]
    assert (u / s, v / s) == pytest.approx((x - (a * x + b * y + c), y), abs=1e-12)
    # from the right view the match is x + d
    assert np.array(pw.rectified_homography(a, b, c, -1.0)).reshape(3, 3)[0] == pytest.approx([1 + a, b, c])
    k, off = pw.rectified_row(tuple(hm.ravel()), 33)
    assert k * x + off == pytest.approx(x - (a * x + b * y + c), abs=1e-4)


def test_bilinear_is_exact_on_a_ramp_and_refuses_the_outside():
    img = (np.arange(6)[None, :] * 2.0 + np.arange(5)[:, None] * 3.0).astype(np.float32)
    assert pw.bilinear(img, 5, 6, 2.25, 1.5) == pytest.approx(2 * 2.25 + 3 * 1.5)
    assert pw.bilinear(img, 5, 6, 5.0, 1.0) == -1.0 and pw.bilinear(img, 5, 6, -0.1, 1.0) == -1.0


def _pair(h=56, w=88):
    right = texture(h, w, seed=5, colour=True, smooth=1.0)
    y, x = np.mgrid[0:h, 0:w]
    left = np.stack([render(right[:, :, k], (0.06 * x - 0.04 * y + 9.0).astype(np.float32)) for k in range(3)], 2)
    return left, right


def _one_source_data(ref, src, t, radius):
    """multi-view PatchMatch's CostData of view ``ref`` with the single source ``src`` (pose R = I, t)."""
    h, w = ref.gray.shape
    Ki = np.linalg.inv(K)
    return CostData(ref=ref.gray, window=ref.window, weights=ref.weights, wsum=ref.wsum, mean=ref.mean, std=ref.std,
                    Kr=K.copy(), Kri=Ki, A=np.eye(3)[None], b=(K @ t)[None], srcs=src.gray[None],
                    sizes=np.array([[w, h]], np.int64), src_depth=np.full((1, h, w), np.nan, np.float32),
                    Rr=np.eye(3)[None], tr=t[None], Ks=K[None].copy(), Ksi=Ki[None].copy()), \
        CostConfig(radius=radius, best_k=1, geo=False, lam=0.0, max_err=1.0)


@pytest.mark.parametrize("view", [0, 1])
def test_two_view_ncc_cost_is_the_multi_view_cost_of_the_one_source_scene(view):
    radius, stride = 4, 2
    left, right = _pair()
    views = plane_views(left, right, radius, stride, cost="ncc")
    ref, oth = views[view], views[1 - view]
    sign = ref.sign
    # the right camera sits at -B along x from the left: from the right view the left one is at +B
    data, config = _one_source_data(ref, oth, np.array([-sign * B, 0.0, 0.0]), radius)
    prm = kernels.KernelParams(0.0, 20.0, 0.6, radius, stride, 0.9, 10.0, 2.0, 0.0, 0.0, 0, 0.1, 1.0, 1, True)
    lut = weight_table(10.0)
    scratch = np.empty(2)
    judged = set()
    for (y, x) in [(28, 44), (10, 30), (2, 60), (50, 5), (28, 86), (0, 0)]:  # inside, near and on the border
        for a, b, c in [(0.06, -0.04, 9.0), (0.0, 0.0, 6.0), (-0.1, 0.05, 14.0), (0.2, 0.1, 3.0)]:
            # the plane of disparity a x + b y + c in this view's pixels: its z-depth at (x, y) and its normal
            d = a * x + b * y + c
            v = np.array([a, b, (c + a * CX + b * CY) / F])
            n = -v / np.linalg.norm(v)
            two = kernels.plane_cost(ref, oth, prm, lut, y, x, a, b, c, np.float32(np.inf))
            multi = plane_cost(y, x, F * B / d, n[0], n[1], n[2], data, config, scratch)
            assert two == pytest.approx(multi, abs=2e-5), (y, x, a, b, c)
            judged.add("valid" if multi < 2.0 else "invalid")
    assert judged == {"valid", "invalid"}  # both a judged window and one the other view does not see
    # the true plane is the cheapest of these at an inner pixel of the left view
    if view == 0:
        costs = [kernels.plane_cost(ref, oth, prm, lut, 28, 44, a, b, c, np.float32(np.inf))
                 for a, b, c in [(0.06, -0.04, 9.0), (0.0, 0.0, 9.0), (0.06, -0.04, 9.5), (0.1, -0.04, 9.0)]]
        assert costs[0] < 1e-3 and min(costs[1:]) > 10 * costs[0]
