"""PatchMatch Stereo's kernels (optimize/patchmatch_kernels.py): the plane cost on exact pairs, the costs the passes
keep, the coarse-window schedule, thread-count determinism and the progress callback."""

import numpy as np
import pytest
from scenes import render, texture

from stereodepth.errors import InvalidInputError
from stereodepth.images import to_gray
from stereodepth.cost.census import census_transform
from stereodepth.optimize import patchmatch_kernels as kernels
from stereodepth.optimize.patchmatch_stereo import (_gradient_x, float_channels, patchmatch_planes,
                                                    weight_table)

FAST = dict(radius=4, stride=1, iterations=3)


def _pair(a=0.06, b=-0.04, c=9.0, h=48, w=80):
    right = texture(h, w, seed=5, colour=True, smooth=1.0)
    y, x = np.mgrid[0:h, 0:w]
    disp = (a * x + b * y + c).astype(np.float32)
    left = np.stack([render(right[:, :, k], disp) for k in range(3)], axis=2)
    return left, right, disp


def _views(left, right, radius, stride):
    out = []
    for v, im in enumerate((left, right)):
        f = float_channels(im)
        out.append(kernels.ViewArrays(f, _gradient_x(f), census_transform(to_gray(f)),
                                      kernels.support_distances(f, radius, stride), (1.0, -1.0)[v], v))
    return out


def _params(radius, stride, ad_weight=0.0, census_weight=1.0, subsample=1):
    return kernels.KernelParams(0.0, 20.0, 0.6, radius, stride, 0.9, 10.0, 2.0, ad_weight, census_weight, 0, 0.1,
                                1.0, subsample)


def test_plane_cost_is_zero_on_the_true_shift_and_grows_away_from_it():
    right = texture(40, 64, seed=3)
    left = np.roll(right, 6, axis=1)
    ref, oth = _views(left, right, 3, 1)
    lut = weight_table(10.0)
    for sub in (1, 2):
        prm = _params(3, 1, subsample=sub)
        true = kernels.plane_cost(ref, oth, prm, lut, 20, 40, 0.0, 0.0, 6.0, np.float32(np.inf))
        assert true == 0.0
        costs = [kernels.plane_cost(ref, oth, prm, lut, 20, 40, 0.0, 0.0, d, np.float32(np.inf))
                 for d in (4.0, 5.0, 5.5, 6.5, 8.0)]
        assert min(costs) > 0.0
    # a half-pixel shift costs the mean of the two integer neighbours' Hamming distances (linear interpolation)
    prm = _params(3, 1)
    c5, c6, c55 = (kernels.plane_cost(ref, oth, prm, lut, 20, 40, 0.0, 0.0, d, np.float32(np.inf))
                   for d in (5.0, 6.0, 5.5))
    assert c55 == pytest.approx(0.5 * (c5 + c6), rel=1e-5)
    # the right view (sign -1) matches x + d
    back = kernels.plane_cost(oth, ref, prm, lut, 20, 30, 0.0, 0.0, 6.0, np.float32(np.inf))
    assert back == 0.0


def test_plane_cost_stops_at_the_bound_and_sums_only_the_inside_of_the_image():
    left, right, _ = _pair()
    ref, oth = _views(left, right, 4, 2)
    lut = weight_table(10.0)
    prm = _params(4, 2, ad_weight=1.0, census_weight=0.1)
    full = kernels.plane_cost(ref, oth, prm, lut, 20, 40, 0.1, 0.0, 3.0, np.float32(np.inf))
    part = kernels.plane_cost(ref, oth, prm, lut, 20, 40, 0.1, 0.0, 3.0, np.float32(full / 4))
    assert full / 4 <= part < full
    corner = kernels.plane_cost(ref, oth, prm, lut, 0, 0, 0.0, 0.0, 0.0, np.float32(np.inf))
    assert np.isfinite(corner) and corner >= 0


def test_kept_costs_are_the_costs_of_the_kept_planes():
    left, right, _ = _pair()
    res = patchmatch_planes(left, right, 20, radius=3, stride=1, iterations=2, coarse_iterations=1)
    ref, oth = _views(left, right, 3, 1)
    prm = _params(3, 1, ad_weight=1.0, census_weight=0.1)
    again = np.empty_like(res.cost_left)
    kernels.score_planes(res.left, again, ref, oth, prm, weight_table(10.0))
    assert np.array_equal(again, res.cost_left)


def test_coarse_schedule_still_recovers_the_slanted_plane():
    left, right, disp = _pair()
    res = patchmatch_planes(left, right, 20, 0, coarse_iterations=1, refine_decay=0.5, **FAST)
    err = np.abs(res.disparity("left") - disp)[8:-8, 20:-8]
    assert np.median(err) < 0.1 and np.mean(err < 0.5) > 0.95
    start = patchmatch_planes(left, right, 20, 0, radius=4, stride=1, iterations=0, coarse_iterations=1)
    assert np.median(np.abs(start.disparity("left") - disp)[8:-8, 20:-8]) > 1.0  # the random start is far off


def test_the_same_planes_with_one_thread_or_two():
    import numba

    left, right, _ = _pair(h=32, w=48)
    for cost in (dict(), dict(ad_weight=0.0, census_weight=1.0)):  # the colour terms; the census alone (tables)
        kwargs = dict(radius=3, stride=1, iterations=2, coarse_iterations=1, refine_decay=0.5, **cost)
        before = numba.get_num_threads()
        try:
            numba.set_num_threads(1)
            one = patchmatch_planes(left, right, 20, **kwargs)
            numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
            two = patchmatch_planes(left, right, 20, **kwargs)
        finally:
            numba.set_num_threads(before)
        assert np.array_equal(one.left, two.left) and np.array_equal(one.right, two.right)
        assert np.array_equal(one.cost_left, two.cost_left)


def test_progress_is_reported_after_every_pass():
    from stereodepth import Pipeline

    left, right, _ = _pair(h=24, w=40)
    calls = []
    patchmatch_planes(left, right, 16, radius=2, iterations=2, progress=lambda d, t: calls.append((d, t)))
    assert calls == [(i, 6) for i in range(1, 7)]
    pipe = Pipeline.preset("slanted")
    pipe.optimizer.params.update(radius=2, iterations=1)
    calls.clear()
    pipe.run(left, right, 16, dense=True, progress=lambda d, t: calls.append((d, t)))
    assert calls[-1] == (4, 4) and len(calls) == 4


@pytest.mark.parametrize("kwargs, match", [
    (dict(refine_decay=0.0), "refine_decay"), (dict(refine_decay=1.5), "refine_decay"),
    (dict(coarse_iterations=-1), "coarse_iterations"), (dict(coarse_iterations=1.5), "coarse_iterations"),
])
def test_bad_schedule_parameters(kwargs, match):
    left, right, _ = _pair(h=24, w=40)
    with pytest.raises(InvalidInputError, match=match):
        patchmatch_planes(left, right, 16, **kwargs)


def _hand_census_cost(ref, oth, lut, radius, stride, y, x, a, b, c):
    # the census-alone plane cost by hand: per window sample inside the image, the support weight times the Hamming
    # distance of the census codes interpolated between the two columns around x' = x_q - s d(q), clamped to the image
    h, w = ref.codes.shape
    side = (2 * radius) // stride + 1
    total = 0.0
    for iy in range(side):
        for ix in range(side):
            yy, xx = y - radius + iy * stride, x - radius + ix * stride
            if not (0 <= yy < h and 0 <= xx < w):
                continue
            xm = min(max(xx - ref.sign * (a * xx + b * yy + c), 0.0), w - 1.0)
            x0 = int(xm)
            x1, f = min(x0 + 1, w - 1), xm - x0
            h0 = bin(int(ref.codes[yy, xx] ^ oth.codes[yy, x0])).count("1")
            h1 = bin(int(ref.codes[yy, xx] ^ oth.codes[yy, x1])).count("1")
            total += float(lut[ref.support[y, x, iy * side + ix]]) * (h0 + f * (h1 - h0))
    return total


def test_census_tables_give_the_interpolated_hamming_of_the_codes_also_at_the_border():
    left, right, _ = _pair(h=40, w=64)
    radius, stride = 4, 2
    views = _views(left, right, radius, stride)
    prm = _params(radius, stride)  # census alone, disparities 0 .. 20, slopes within 0.6
    tabled = kernels.with_hamming(views, prm)
    lut = weight_table(1e5)  # weights near 1: any wrong distance shows
    rng = np.random.default_rng(1)
    h, w = 40, 64
    pixels = [(0, 0), (0, w - 1), (h - 1, 0), (h - 1, w - 1), (2, 30), (20, 1), (20, 62), (37, 3)]
    pixels += [(int(rng.integers(h)), int(rng.integers(w))) for _ in range(12)]
    for v in range(2):
        ref, oth = tabled[v], tabled[1 - v]
        lo, n = ref.hamming_lo, ref.hamming.shape[2]
        assert ref.hamming.shape[:2] == (h, w) and n == kernels.hamming_columns(ref.sign, prm)[1] >= 21
        y, x = 11, 50
        cols = np.clip(x + lo + np.arange(n), 0, w - 1)
        assert [bin(int(ref.codes[y, x] ^ oth.codes[y, c])).count("1") for c in cols] == list(ref.hamming[y, x])
        # the tables alone: with the codes zeroed a cost that still read them would be 0
        blind = ref._replace(codes=np.zeros_like(ref.codes))
        for y, x in pixels:
            for _ in range(4):
                a, b = rng.uniform(-0.6, 0.6, 2)
                c = rng.uniform(0.0, 20.0) - a * x - b * y
                hand = _hand_census_cost(views[v], views[1 - v], lut, radius, stride, y, x, a, b, c)
                got = kernels.plane_cost(blind, oth, prm, lut, y, x, a, b, c, np.float32(np.inf))
                assert got == pytest.approx(hand, rel=1e-5, abs=1e-3), (v, y, x, a, b, c)
                assert hand > 0
        # a plane the tables do not cover (disparity 45 at the centre) falls back to the codes
        hand = _hand_census_cost(views[v], views[1 - v], lut, radius, stride, 20, 30, 0.0, 0.0, 45.0)
        got = kernels.plane_cost(ref, oth, prm, lut, 20, 30, 0.0, 0.0, 45.0, np.float32(np.inf))
        assert got == pytest.approx(hand, rel=1e-5, abs=1e-3)


def test_census_tables_give_the_codes_path_costs():
    # the same two Hamming distances a sample; the compiler may order a row's float32 sum differently in the two
    # loops, so the costs agree to float32 rounding (on ArtL and Teddy the preset's disparities are bit-identical)
    left, right, _ = _pair(h=48, w=80)
    lut = weight_table(20.0)
    rng = np.random.default_rng(2)
    planes = np.empty((48, 80, 3))
    planes[:, :, :2] = rng.uniform(-0.6, 0.6, (48, 80, 2))
    yy, xx = np.mgrid[0:48, 0:80]
    planes[:, :, 2] = rng.uniform(0, 20, (48, 80)) - planes[:, :, 0] * xx - planes[:, :, 1] * yy
    for radius, stride in ((14, 2), (4, 2), (3, 1)):
        views = _views(left, right, radius, stride)
        prm = _params(radius, stride)
        tabled = kernels.with_hamming(views, prm)
        for v in range(2):
            want, got = np.empty((48, 80), np.float32), np.empty((48, 80), np.float32)
            kernels.score_planes(planes, want, views[v], views[1 - v], prm, lut)
            kernels.score_planes(planes, got, tabled[v], tabled[1 - v], prm, lut)
            assert want.min() > 0
            np.testing.assert_allclose(got, want, rtol=2e-5)  # float32 rounding of ~225 terms
    assert kernels.with_hamming(views, _params(3, 1, ad_weight=1.0))[0].hamming.size == 0  # colour terms: no tables
    n = sum(kernels.hamming_columns(v.sign, prm)[1] for v in views)
    assert kernels.with_hamming(views, prm, 48 * 80 * n - 1)[0].hamming.size == 0  # over the budget: no tables
    assert kernels.with_hamming(views, prm, 48 * 80 * n)[0].hamming.shape == (48, 80, n // 2)


def test_support_distances_are_the_truncated_l1_colour_distances_of_the_window_samples():
    rng = np.random.default_rng(4)
    for image in (rng.uniform(0, 120, (9, 11, 3)).astype(np.float32),
                  rng.uniform(0, 400, (9, 11, 1)).astype(np.float32)):
        radius, stride = 3, 2
        got = kernels.support_distances(image, radius, stride)
        side = (2 * radius) // stride + 1
        assert got.shape == (9, 11, side * side)
        for y, x in ((0, 0), (4, 5), (8, 10), (2, 9)):
            for iy in range(side):
                for ix in range(side):
                    yy, xx = y - radius + iy * stride, x - radius + ix * stride
                    want = 255
                    if 0 <= yy < 9 and 0 <= xx < 11:
                        want = min(int(np.abs(image[y, x] - image[yy, xx]).sum(dtype=np.float32)), 255)
                    assert got[y, x, iy * side + ix] == want
    assert (kernels.support_distances(image, 2, 1)[:, :, 12] == 0).all()  # the centre sample of a 5 x 5 window


def test_an_absolute_first_step_and_a_larger_last_one_draw_fewer_perturbations():
    # the perturbations' sizes halve from refine_dz down to min_dz: with min_dz above refine_dz there is no draw
    left, right, _ = _pair(h=32, w=48)
    ref, oth = _views(left, right, 3, 1)
    lut = weight_table(10.0)
    planes = np.zeros((32, 48, 3))
    planes[:, :, 2] = 5.0
    cost = np.empty((32, 48), np.float32)
    prm = _params(3, 1)._replace(refine_dz=0.5, min_dz=0.6)
    kernels.score_planes(planes, cost, ref, oth, prm, lut)
    kept, c_kept = planes.copy(), cost.copy()
    kernels.refine_planes(kept, c_kept, planes.copy(), ref, oth, prm, lut, 0, np.zeros((32, 48), np.int32), 1)
    assert np.array_equal(kept, planes)
    # a first step of 4 px from a plane 4 px off finds better planes at most pixels
    prm = prm._replace(refine_dz=4.0, min_dz=0.1)
    kernels.refine_planes(kept, c_kept, planes.copy(), ref, oth, prm, lut, 0, np.zeros((32, 48), np.int32), 1)
    assert (c_kept < cost).mean() > 0.5
