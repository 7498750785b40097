"""Refinement steps on hand-made cases: sub-pixel fits, left-right check, uniqueness, median, speckles, chain."""

import numpy as np
import pytest

import scenes
from stereodepth.cost.census import census
from stereodepth.cost.volume import CostVolume
from stereodepth.errors import ConfigError, InvalidInputError
from stereodepth.optimize.sgm import semi_global_matching
from stereodepth.optimize.wta import winner_take_all, winners
from stereodepth.refine import left_right_check, median_filter, remove_speckles, uniqueness_mask
from stereodepth.refine.chain import Refinement
from stereodepth.refine.subpixel import refine_subpixel, subpixel_offsets


def _curve(values):
    return CostVolume(np.array(values, np.float32).reshape(1, 1, -1), 0, 100.0)


def test_parabola_vertex_by_hand():
    # c(-1) = 4, c(0) = 1, c(+1) = 2  ->  offset (4 - 2) / (2 (4 - 2 + 2)) = 0.25
    off = subpixel_offsets(_curve([9, 4, 1, 2, 9]), np.array([[2]]), method="parabola")
    assert off[0, 0] == pytest.approx(0.25)


def test_equiangular_by_hand():
    # offset (4 - 2) / (2 (max(4, 2) - 1)) = 1/3
    off = subpixel_offsets(_curve([9, 4, 1, 2, 9]), np.array([[2]]), method="equiangular")
    assert off[0, 0] == pytest.approx(1 / 3)


def test_subpixel_leaves_ends_and_flat_minima_alone():
    vol = _curve([1, 5, 5, 5, 0])
    assert subpixel_offsets(vol, np.array([[0]]))[0, 0] == 0
    assert subpixel_offsets(vol, np.array([[4]]))[0, 0] == 0
    assert subpixel_offsets(_curve([3, 3, 3]), np.array([[1]]))[0, 0] == 0
    with pytest.raises(InvalidInputError, match="sub-pixel"):
        subpixel_offsets(vol, np.array([[1]]), method="cubic")


def test_subpixel_improves_a_slanted_plane():
    sc = scenes.slanted()
    sol = semi_global_matching(census(sc.left, sc.right, sc.max_disparity), sc.left, paths=8, p1=7, p2=86)
    m = scenes.interior(sc)
    integer_err = np.abs(sol.disparity - sc.disparity)[m].mean()
    sub = refine_subpixel(sol.volume, sol.disparity, method="parabola")
    assert np.abs(sub - sc.disparity)[m].mean() < integer_err * 0.9


def test_left_right_check_by_hand():
    left = np.array([[np.nan, 1, 1, 2, 2, 0]], np.float32).repeat(8, 0)
    right = np.array([[1, 1, 5, 2, 0, 0]], np.float32).repeat(8, 0)
    out = left_right_check(np.pad(left, ((0, 0), (0, 2)), constant_values=0),
                           np.pad(right, ((0, 0), (0, 2)), constant_values=0), 0.5)
    # x=1: d=1 -> xr=0, dR=1 ok; x=2: xr=1 dR=1 ok; x=3: d=2 -> xr=1, dR=1: |2-1| > .5 -> NaN;
    # x=4: xr=2, dR=5 -> NaN; x=5: d=0 -> xr=5, dR=0 ok
    np.testing.assert_array_equal(np.isnan(out[0, :6]), [True, False, False, True, True, False])


def test_left_right_check_invalidates_occlusions_on_a_step():
    sc = scenes.steps(levels=(4, 14))
    sol = semi_global_matching(census(sc.left, sc.right, sc.max_disparity), sc.left, paths=8, p1=7, p2=86)
    win = winners(sol.volume)
    right = (win.right_index + sol.volume.d_min).astype(np.float32)
    out = left_right_check(sol.disparity, right, 1.0)
    # the 10 px step at x = 48 leaves 10 right columns (34..43) claimed by two left segments: about 10 columns
    # near the step fail the check, the rest of the image passes
    column_nan = np.isnan(out[8:-8]).mean(axis=0)
    assert (column_nan[36:60] > 0.5).sum() >= 8
    assert column_nan[12:36].max() < 0.05 and column_nan[62:90].max() < 0.05


def test_right_winners_match_brute_force():
    rng = np.random.default_rng(2)
    data = rng.integers(0, 50, (4, 12, 5)).astype(np.uint16)
    vol = CostVolume(data, 1, 50.0)
    win = winners(vol)
    for y in range(4):
        for xr in range(12):
            cands = [(data[y, xr + d + 1, d], d) for d in range(5) if 0 <= xr + d + 1 < 12]
            assert win.right_index[y, xr] == (min(cands)[1] if cands else -1)
    np.testing.assert_array_equal(win.index, data.argmin(axis=2))
    second = [[min([data[y, x, d] for d in range(5) if abs(d - win.index[y, x]) > 1], default=np.inf)
               for x in range(12)] for y in range(4)]
    np.testing.assert_array_equal(win.second, np.array(second, np.float32))


def test_uniqueness_by_hand():
    best = np.array([10, 10, 0], np.float32)
    second = np.array([10.5, 20, np.inf], np.float32)
    np.testing.assert_array_equal(uniqueness_mask(best, second, 0.1), [False, True, True])


@pytest.mark.parametrize("size", [3, 5])
@pytest.mark.parametrize("shape", [(1, 7), (7, 1), (2, 2), (3, 3), (5, 6), (20, 31)])
@pytest.mark.parametrize("nan_fraction", [0.0, 0.03, 0.5, 0.95])
def test_median_networks_and_slow_path_agree_with_numpy(size, shape, nan_fraction):
    # the vectorised networks (3 x 3, 5 x 5) and the sorted slow path, against numpy's nanmedian
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    d = rng.uniform(0, 60, shape).astype(np.float32)
    d[rng.random(shape) < nan_fraction] = np.nan
    out = median_filter(d, size=size)
    h, w = shape
    r = size // 2
    for y in range(h):
        for x in range(w):
            if np.isnan(d[y, x]):
                assert np.isnan(out[y, x])
            else:
                win = d[max(0, y - r):y + r + 1, max(0, x - r):x + r + 1]
                assert out[y, x] == np.float32(np.nanmedian(win))


@pytest.mark.parametrize("n_in,n_wires", [(9, 16), (13, 16), (25, 32)])
def test_median_network_selects_the_middle_values(n_in, n_wires):
    # the 0-1 principle: a comparator network selects order statistics iff it does on every 0-1 input;
    # exhaustive for 9 and 13 inputs, 20000 random ones for 25
    from stereodepth.refine.median import _median_network

    net = _median_network(n_in, n_wires)
    if n_in <= 13:
        inputs = (np.arange(2 ** n_in)[:, None] >> np.arange(n_in)) & 1
    else:
        inputs = np.random.default_rng(0).integers(0, 2, (20000, n_in))
    wires = np.ones((len(inputs), n_wires), np.int64)
    wires[:, :n_in] = inputs
    for i, j in net:
        wires[:, i], wires[:, j] = np.minimum(wires[:, i], wires[:, j]), np.maximum(wires[:, i], wires[:, j])
    ordered = np.sort(inputs, axis=1)
    for k in (n_in // 2 - 1, n_in // 2):
        np.testing.assert_array_equal(wires[:, k], ordered[:, k])


def test_median5_matches_scipy_inside_and_keeps_numpys_rule_at_nan():
    # the vectorised 5 x 5 network (min/max intrinsics) against scipy.ndimage on a NaN-free map, away from the
    # border (scipy reflects there, this filter clips the window), with ties, infinities and a wide value range
    from scipy import ndimage

    rng = np.random.default_rng(5)
    d = rng.integers(-3, 4, (40, 57)).astype(np.float32) * np.float32(17.25)
    d[rng.random(d.shape) < 0.3] *= np.float32(1e3)
    d[3, 7], d[20, 30] = np.inf, -np.inf
    out = median_filter(d, size=5)
    np.testing.assert_array_equal(out[2:-2, 2:-2], ndimage.median_filter(d, size=5)[2:-2, 2:-2])
    # by hand: a 5 x 5 block 1..25 with NaN at 25 and 24 -> the median of 1..23 is 12; one NaN more (23) -> the
    # mean of the two middle values of 1..22, 11.5
    block = np.arange(1, 26, dtype=np.float32).reshape(5, 5)
    block[4, 4] = block[4, 3] = np.nan
    assert median_filter(block, size=5)[2, 2] == 12.0
    block[4, 2] = np.nan
    assert median_filter(block, size=5)[2, 2] == 11.5
    assert np.isnan(median_filter(np.full((6, 6), np.nan, np.float32), size=5)).all()


def test_median_ignores_nan_and_matches_numpy():
    rng = np.random.default_rng(0)
    d = rng.random((12, 13)).astype(np.float32)
    d[rng.random(d.shape) < 0.2] = np.nan
    out = median_filter(d, size=3)
    for y in range(12):
        for x in range(13):
            if np.isnan(d[y, x]):
                assert np.isnan(out[y, x])
            else:
                win = d[max(0, y - 1):y + 2, max(0, x - 1):x + 2]
                assert out[y, x] == pytest.approx(np.nanmedian(win))
    with pytest.raises(InvalidInputError):
        median_filter(d, size=4)


def test_speckles_removes_small_islands_only():
    d = np.full((20, 20), 5.0, np.float32)
    d[3:5, 3:5] = 30.0          # 4-pixel island
    d[10:18, 10:18] = 12.0      # 64-pixel region
    d[0, 19] = np.nan
    out = remove_speckles(d, max_size=10, max_diff=1.0)
    assert np.isnan(out[3:5, 3:5]).all()
    assert (out[10:18, 10:18] == 12).all() and (out[6:9, 6:9] == 5).all()
    # a gentle slope is one region, not speckles
    ramp = np.tile(np.arange(20, dtype=np.float32) * 0.5, (20, 1))
    assert np.isfinite(remove_speckles(ramp, max_size=100, max_diff=1.0)).all()


def test_chain_switches_and_dense():
    sc = scenes.steps()
    sol = semi_global_matching(census(sc.left, sc.right, sc.max_disparity), sc.left)
    off = Refinement(subpixel="none", left_right_check=False, median_size=0, speckle_size=0)
    np.testing.assert_array_equal(off.apply(sol), sol.disparity)
    full = Refinement()
    sparse = full.apply(sol)
    assert np.isnan(sparse).any()
    dense = full.apply(sol, dense=True)
    assert np.isfinite(dense).all()
    np.testing.assert_array_equal(dense[np.isfinite(sparse)], sparse[np.isfinite(sparse)])
    with pytest.raises(ConfigError):
        Refinement(subpixel="spline")
    with pytest.raises(ConfigError):
        Refinement(median_size=4)


def test_wta_ties_go_to_the_smallest_disparity():
    vol = CostVolume(np.array([[[3, 1, 1, 2]]], np.uint8).repeat(2, 0), 5, 9.0)
    assert winner_take_all(vol).disparity[0, 0] == 6
