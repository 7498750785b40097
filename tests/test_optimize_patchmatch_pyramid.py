"""Coarse-to-fine PatchMatch Stereo (``patchmatch_planes(..., levels > 1)``, optimize/patchmatch_pyramid.py): the
pyramid's hand values, the plane carried up, and a slanted plane with exact disparities recovered."""

import numpy as np
import pytest
from test_optimize_patchmatch_stereo import _slanted_pair

from stereodepth.errors import InvalidInputError
from stereodepth.optimize.patchmatch_pyramid import halve_image, level_window, upsample_planes
from stereodepth.optimize.patchmatch_stereo import patchmatch_planes, plane_disparity

CORE = (slice(8, -8), slice(20, -8))  # away from the left band (x - d < 0) and the border


def test_halve_image_box_average_and_odd_edge():
    im = np.arange(15, dtype=np.uint8).reshape(3, 5)
    out = halve_image(im)
    assert out.shape == (2, 3) and out.dtype == np.float32
    assert out[0, 0] == (0 + 1 + 5 + 6) / 4
    assert out[0, 2] == (4 + 4 + 9 + 9) / 4  # the odd last column repeated
    assert out[1, 0] == (10 + 11 + 10 + 11) / 4  # the odd last row repeated
    assert halve_image(np.zeros((4, 6, 3), np.uint8)).shape == (2, 3, 3)


def test_upsampled_plane_is_the_same_surface_at_the_fine_coordinates():
    a, b, c = 0.2, -0.1, 5.0
    coarse = np.broadcast_to(np.array([a, b, c]), (4, 5, 3)).copy()
    fine = upsample_planes(coarse, (8, 9), -100.0, 100.0)
    yf, xf = np.mgrid[0:8, 0:9]
    # the fine pixel (x_f, y_f) is the coarse point ((x_f - 1/2) / 2, (y_f - 1/2) / 2); disparities double
    expected = 2 * (a * (xf - 0.5) / 2 + b * (yf - 0.5) / 2 + c)
    assert np.allclose(plane_disparity(fine), expected, atol=1e-5)
    assert np.allclose(fine[:, :, :2], [a, b])
    clipped = upsample_planes(coarse, (8, 9), 0.0, 10.0)
    d = plane_disparity(clipped)
    assert d.max() <= 10.0 and d.min() >= 0.0


def test_level_window():
    assert level_window(14, 2, 0) == (14, 2)
    assert level_window(14, 2, 1) == (7, 1)
    assert level_window(14, 2, 2) == (4, 1)
    assert level_window(1, 1, 3) == (1, 1)


@pytest.mark.parametrize("levels", [2, 3])
def test_coarse_to_fine_recovers_the_slanted_plane(levels):
    left, right, disp = _slanted_pair(h=64, w=96)
    kw = dict(radius=4, stride=1, iterations=3, levels=levels)
    res = patchmatch_planes(left, right, 20, 0, **kw)
    err = np.abs(res.disparity() - disp)[CORE]
    assert np.median(err) < 0.1 and np.mean(err < 0.5) > 0.95
    assert abs(np.median(res.left[:, :, 0][CORE]) - 0.06) < 0.02  # one fine iteration: slopes to 0.02
    # stubs fail the same bounds: the coarse planes carried up without the fine pass, and the random start
    for stub in (dict(kw, fine_iterations=0), dict(kw, levels=1, iterations=0)):
        err = np.abs(patchmatch_planes(left, right, 20, 0, **stub).disparity() - disp)[CORE]
        assert np.median(err) > 0.1 or np.mean(err < 0.5) < 0.95


def test_the_fine_levels_cheaper_schedule_still_recovers_the_slanted_plane():
    # a sparser full-size window (the slanted preset's), a 1 px first step, every second window sample
    left, right, disp = _slanted_pair(h=64, w=96)
    kw = dict(radius=4, stride=1, iterations=3, levels=2)
    for fine in (dict(full_stride=2), dict(fine_dz=1.0), dict(fine_dz=2.0, fine_min_dz=0.2, fine_subsample=2)):
        res = patchmatch_planes(left, right, 20, 0, **kw, **fine)
        err = np.abs(res.disparity() - disp)[CORE]
        assert np.median(err) < 0.1 and np.mean(err < 0.5) > 0.95
    # the fine pass is what gets there: with min_dz above the first step it only propagates the coarse planes
    coarse = patchmatch_planes(left, right, 20, 0, **kw, fine_dz=0.5, fine_min_dz=0.6)
    full = patchmatch_planes(left, right, 20, 0, **kw, fine_dz=1.0)
    assert np.abs(coarse.disparity() - disp)[CORE].mean() > np.abs(full.disparity() - disp)[CORE].mean()


def test_one_level_is_the_single_scale_schedule_bit_for_bit():
    left, right, _ = _slanted_pair(h=32, w=48)
    res = patchmatch_planes(left, right, 20, 0, radius=3, stride=1, iterations=2, seed=3, levels=1,
                            fine_iterations=3, fine_refine=0.5, fine_dz=2.0, fine_min_dz=0.3, fine_subsample=2,
                            full_stride=3)  # the fine-level settings do nothing at 1 level
    # today's schedule (commit 70cbbfd, before the pyramid) gave these sums on this pair
    assert float(res.left.sum()) == pytest.approx(14607.392181579049, abs=1e-6)
    assert float(res.right.sum()) == pytest.approx(12743.839847537616, abs=1e-6)
    assert float(res.cost_left.sum()) == pytest.approx(4309.763671875, abs=1e-3)
    again = patchmatch_planes(left, right, 20, 0, radius=3, stride=1, iterations=2, seed=3)
    assert np.array_equal(res.left, again.left) and np.array_equal(res.right, again.right)


def test_coarse_to_fine_is_deterministic_and_reports_every_pass():
    left, right, _ = _slanted_pair(h=32, w=48)
    seen = []
    kw = dict(radius=3, stride=1, iterations=2, levels=2, fine_iterations=1)
    a = patchmatch_planes(left, right, 20, 0, progress=lambda d, t: seen.append((d, t)), **kw)
    b = patchmatch_planes(left, right, 20, 0, **kw)
    assert np.array_equal(a.left, b.left) and np.array_equal(a.cost_right, b.cost_right)
    assert seen == [(i, 10) for i in range(1, 11)]  # 2 (1 + 2) at the coarse level, 2 (1 + 1) at the fine one


@pytest.mark.parametrize("kwargs, match", [
    (dict(levels=0), "levels"), (dict(fine_iterations=-1), "fine_iterations"), (dict(fine_refine=0.0), "fine_refine"),
    (dict(fine_dz=-1.0), "fine_dz"), (dict(fine_min_dz=0.0), "fine_min_dz"), (dict(full_stride=0), "full_stride"),
    (dict(fine_subsample=0), "fine_subsample"),
])
def test_bad_pyramid_parameters(kwargs, match):
    left, right, _ = _slanted_pair(h=24, w=40)
    with pytest.raises(InvalidInputError, match=match):
        patchmatch_planes(left, right, 16, **kwargs)


def test_a_small_pair_runs_fewer_levels():
    left, right, _ = _slanted_pair(h=24, w=40)  # halved once it would be 12 px high, under MIN_LEVEL_SIDE
    kw = dict(radius=2, stride=1, iterations=1)
    a = patchmatch_planes(left, right, 16, levels=3, **kw)
    b = patchmatch_planes(left, right, 16, levels=1, **kw)
    assert np.array_equal(a.left, b.left) and np.array_equal(a.right, b.right)
