"""Stereo-mono fusion on synthetic pairs where the right answer is known."""

import numpy as np
import pytest

from stereodepth.errors import InvalidInputError
from stereodepth.aggregate.guided_filter import guided_filter_slices
from stereodepth.refine.mono_fusion import fuse_with_prior, stereo_confidence
from stereodepth.cost.volume import CostVolume


def _scene(seed=0):
    rng = np.random.default_rng(seed)
    h, w = 60, 90
    truth = np.full((h, w), 10.0, np.float32)
    truth[:, 40:] = 25.0  # a foreground block on the right: a depth edge at x = 40
    image = np.where(truth > 15, 200, 60).astype(np.uint8) + rng.integers(0, 5, (h, w)).astype(np.uint8)
    stereo = truth + rng.normal(0, 0.1, (h, w)).astype(np.float32)
    stereo[:, 30:40] = np.nan   # occluded band left of the edge
    stereo[5:25, 38:55] = np.nan  # a textureless hole on the foreground that joins the occluded band
    prior = 0.02 * truth + 0.1  # relative inverse depth: an unknown affine map of the truth
    return truth, image, stereo, prior


def test_holes_take_the_aligned_prior_and_trusted_pixels_stay():
    truth, image, stereo, prior = _scene()
    out = fuse_with_prior(stereo, prior, image, blend_radius=0)
    assert out.alignment.scale == pytest.approx(50.0, rel=1e-2) and out.alignment.shift == pytest.approx(-5.0, abs=0.2)
    holes = ~np.isfinite(stereo)
    assert np.abs(out.disparity[holes] - truth[holes]).max() < 0.2
    assert np.array_equal(out.disparity[~holes], stereo[~holes])
    assert np.isfinite(out.disparity).all() and out.trusted.sum() == (~holes).sum()


def test_a_core_style_fill_is_worse_than_the_fusion_in_the_holes():
    # background-favouring fill gets the textureless foreground hole wrong; the prior gets it right
    from stereodepth.refine import fill_background

    truth, image, stereo, prior = _scene()
    holes = ~np.isfinite(stereo)
    fused = fuse_with_prior(stereo, prior, image).disparity
    core = fill_background(stereo)
    assert np.mean(np.abs(fused[holes] - truth[holes]) > 1) < 0.02
    assert np.mean(np.abs(core[holes] - truth[holes]) > 1) > 0.2


def test_metric_prior_in_depth_space():
    truth, image, stereo, _ = _scene()
    depth = 1000.0 / truth  # metric depth of a rig with f B = 1000
    out = fuse_with_prior(stereo, depth, image, prior_space="depth", blend_radius=0)
    holes = ~np.isfinite(stereo)
    assert np.abs(out.disparity[holes] - truth[holes]).max() < 0.2


def test_low_confidence_pixels_are_replaced_too():
    truth, image, stereo, prior = _scene()
    wrong = stereo.copy()
    wrong[40:50, 10:20] = 3.0  # confident-looking garbage, flagged by the confidence map
    conf = np.ones_like(stereo)
    conf[40:50, 10:20] = 0.0
    out = fuse_with_prior(wrong, prior, image, confidence=conf, blend_radius=0)
    assert np.abs(out.disparity[40:50, 10:20] - 10.0).max() < 0.2


def test_confidence_from_the_volume_ranks_a_sharp_minimum_above_a_flat_one():
    h, w, n = 20, 20, 16
    data = np.full((h, w, n), 10.0, np.float32)
    data[:, :10, 5] = 1.0    # sharp, unique minimum on the left half
    data[:, 10:, 5] = 9.9    # nearly flat on the right half
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (h, w)).astype(np.uint8)  # textured everywhere
    disp = np.full((h, w), 5.0, np.float32)
    disp[0, 0] = np.nan
    conf = stereo_confidence(disp, image, volume=CostVolume(data, 0, 10.0))
    assert conf[0, 0] == 0
    assert conf[5:15, 2:8].min() > 5 * conf[5:15, 12:18].max()
    flat = stereo_confidence(disp, np.full((h, w), 128, np.uint8))
    assert flat[5:15, 5:15].max() < 0.05  # no texture, no confidence


def test_the_blend_weights_guided_filter_preserves_edges_of_the_guide():
    guide = np.zeros((30, 30), np.float32)
    guide[:, 15:] = 255
    src = (guide > 0).astype(np.float32)
    out = guided_filter_slices(src[:, :, None], guide, radius=4, eps=1.0)[:, :, 0]
    assert np.abs(out - src).max() < 0.02  # an edge in the guide stays sharp
    blurred = guided_filter_slices(src[:, :, None], np.zeros_like(guide), radius=4, eps=1.0)[:, :, 0]
    assert 0.3 < blurred[15, 15] < 0.7  # without guide edges it is a box blur


def test_bad_input():
    truth, image, stereo, prior = _scene()
    with pytest.raises(InvalidInputError, match="one \\(H, W\\)"):
        fuse_with_prior(stereo, prior[:, :-1], image)
    with pytest.raises(InvalidInputError, match="at least 3"):
        fuse_with_prior(np.full_like(stereo, np.nan), prior, image)
    with pytest.raises(InvalidInputError, match="prior_space"):
        fuse_with_prior(stereo, prior, image, prior_space="disparity")
