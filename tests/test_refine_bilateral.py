"""MC-CNN's disparity bilateral filter: hand values, edges kept, noise reduced, NaN rules, bad input."""

import numpy as np
import pytest

from stereodepth.errors import ConfigError, InvalidInputError
from stereodepth.refine.bilateral import bilateral_disparity_filter
from stereodepth.refine.chain import Refinement


def test_hand_value_on_a_small_map():
    d = np.array([[1.0, 2.0, 9.0]], np.float32)
    out = bilateral_disparity_filter(d, sigma=1.0, threshold=2.0)
    g1 = np.exp(-0.5)  # weight of a neighbour one pixel away
    # pixel 0: itself and pixel 1 (|2 - 1| < 2); pixel 1: pixels 0 and 1 (9 is 7 away); pixel 2: only itself
    assert out[0, 0] == pytest.approx((1 + 2 * g1) / (1 + g1), rel=1e-6)
    assert out[0, 1] == pytest.approx((2 + 1 * g1) / (1 + g1), rel=1e-6)
    assert out[0, 2] == pytest.approx(9.0)


def test_keeps_a_depth_edge_and_averages_noise_on_a_plane():
    rng = np.random.default_rng(0)
    truth = np.where(np.arange(60)[None, :] < 30, 10.0, 25.0).repeat(40, 0).astype(np.float32)
    noisy = truth + rng.normal(0, 0.4, truth.shape).astype(np.float32)
    out = bilateral_disparity_filter(noisy, sigma=1.67, threshold=2.0)
    assert np.abs(out - truth).mean() < 0.4 * np.abs(noisy - truth).mean()
    # no pixel is pulled across the 15 px edge
    assert np.abs(out - truth).max() < 1.5


def test_nan_stays_nan_and_is_left_out_of_the_means():
    d = np.full((5, 5), 4.0, np.float32)
    d[2, 2] = np.nan
    d[0, 0] = 5.0
    out = bilateral_disparity_filter(d, sigma=1.0, threshold=3.0)
    assert np.isnan(out[2, 2]) and np.isfinite(np.delete(out.ravel(), 12)).all()
    assert 4.0 < out[0, 0] < 5.0 and 4.0 < out[0, 1] < 4.5


def test_bad_input():
    with pytest.raises(InvalidInputError, match="sigma > 0"):
        bilateral_disparity_filter(np.zeros((3, 3)), sigma=0.0)
    with pytest.raises(InvalidInputError, match="threshold > 0"):
        bilateral_disparity_filter(np.zeros((3, 3)), threshold=-1.0)
    with pytest.raises(InvalidInputError, match=r"\(H, W\)"):
        bilateral_disparity_filter(np.zeros((3, 3, 2)))
    with pytest.raises(ConfigError, match="bilateral_sigma"):
        Refinement(bilateral_sigma=-1.0)
    with pytest.raises(ConfigError, match="bilateral_threshold"):
        Refinement(bilateral_sigma=1.0, bilateral_threshold=0.0)


def test_chain_runs_it_last_and_only_when_asked():
    from stereodepth.cost.volume import CostVolume
    from stereodepth.optimize.wta import winner_take_all

    rng = np.random.default_rng(1)
    vol = CostVolume(rng.random((20, 30, 8)).astype(np.float32), 0, 1.0)
    sol = winner_take_all(vol)
    base = dict(subpixel="none", left_right_check=False, median_size=0, speckle_size=0)
    plain = Refinement(**base).apply(sol, dense=True)
    smooth = Refinement(**base, bilateral_sigma=1.0, bilateral_threshold=3.0).apply(sol, dense=True)
    assert np.array_equal(smooth, bilateral_disparity_filter(plain, sigma=1.0, threshold=3.0))
    assert not np.array_equal(smooth, plain)
