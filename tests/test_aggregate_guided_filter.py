import numpy as np
import pytest

import scenes
from agg_helpers import check_recovery, constant_volume
from stereodepth.aggregate.guided_filter import guided_filter
from stereodepth.cost.volume import CostVolume
from stereodepth.errors import InvalidInputError


def test_reproduces_a_cost_that_is_affine_in_the_guide():
    # q = a I + b exactly when p = a I + b, with eps -> 0: the filter's defining property (He et al. 2010)
    guide = scenes.texture(30, 40, colour=True).astype(np.float32)
    p = 0.5 * guide[:, :, 0] - 0.2 * guide[:, :, 2] + 3.0
    vol = CostVolume(np.ascontiguousarray(p[:, :, None]), 0, 1e4)
    out = guided_filter(vol, guide, radius=3, eps=1e-4).data[:, :, 0]
    assert np.allclose(out, p, atol=0.05)


def test_gray_guide_matches_the_closed_form_on_a_flat_window():
    guide = np.full((9, 9), 80.0, np.float32)   # var = 0: a = 0, b = mean(p)
    p = np.arange(81, dtype=np.float32).reshape(9, 9, 1)
    out = guided_filter(CostVolume(p, 0, 1e4), guide, radius=1, eps=1.0).data[:, :, 0]
    # two box means of radius 1 = a 5x5 mean with weights (1,2,3,2,1)^2 / 81; at the centre of a ramp: unchanged
    assert np.isclose(out[4, 4], 40.0, atol=1e-3)


def test_constant_volume_and_invalid_entries():
    vol = constant_volume()
    out = guided_filter(vol, np.random.default_rng(1).random((12, 16)).astype(np.float32) * 255, radius=2)
    assert np.allclose(out.data[:, 3:], 3.0, atol=1e-4)
    assert (out.data[:, 0, 1:] == 100.0).all()


def test_larger_radius_smooths_more():
    s = scenes.steps()
    vol = CostVolume(np.random.default_rng(0).random((48, 96, 4)).astype(np.float32), 0, 1.0)
    small = guided_filter(vol, s.left.astype(np.float32), radius=2).data
    large = guided_filter(vol, s.left.astype(np.float32), radius=20).data
    assert large.std() < small.std() < vol.data.std()


def test_improves_wta_and_sgm():
    check_recovery(guided_filter, colour=True, radius=5, eps=50.0)


def test_needs_the_guide():
    with pytest.raises(InvalidInputError, match="needs the left image"):
        guided_filter(constant_volume(), None)
    with pytest.raises(InvalidInputError, match="cost volume is 16x12"):
        guided_filter(constant_volume(), np.zeros((10, 10), np.float32))


def _reference_guided_filter(p: np.ndarray, guide: np.ndarray, radius: int, eps: float) -> np.ndarray:
    """He, Sun & Tang (ECCV 2010), Algorithm 1 written out per window in float64: for every window w_k (clipped to
    the image) a_k = (Sigma_k + eps U)^-1 (mean_k(I p) - mu_k mean_k(p)), b_k = mean_k(p) - a_k . mu_k, and q_i
    = mean over the windows k that cover i of (a_k . I_i + b_k)."""
    h, w = p.shape
    g = guide.reshape(h, w, -1).astype(np.float64)
    c = g.shape[2]
    a = np.empty((h, w, c))
    b = np.empty((h, w))
    for y in range(h):
        for x in range(w):
            ys, xs = slice(max(0, y - radius), y + radius + 1), slice(max(0, x - radius), x + radius + 1)
            gi = g[ys, xs].reshape(-1, c)
            pi = p[ys, xs].reshape(-1).astype(np.float64)
            mu = gi.mean(axis=0)
            sigma = (gi - mu).T @ (gi - mu) / len(gi)
            cov_ip = (gi * pi[:, None]).mean(axis=0) - mu * pi.mean()
            a[y, x] = np.linalg.solve(sigma + eps * np.eye(c), cov_ip)
            b[y, x] = pi.mean() - a[y, x] @ mu
    q = np.empty((h, w))
    for y in range(h):
        for x in range(w):
            ys, xs = slice(max(0, y - radius), y + radius + 1), slice(max(0, x - radius), x + radius + 1)
            q[y, x] = a[ys, xs].reshape(-1, c).mean(axis=0) @ g[y, x] + b[ys, xs].mean()
    return q


@pytest.mark.parametrize("colour", [False, True])
def test_matches_a_brute_force_guided_filter(colour):
    rng = np.random.default_rng(3)
    h, w, n = 13, 17, 3
    guide = (scenes.texture(h, w, colour=colour).astype(np.float32) + rng.normal(0, 10, (h, w, 3) if colour
                                                                                  else (h, w))).astype(np.float32)
    data = rng.random((h, w, n)).astype(np.float32) * 40
    vol = CostVolume(data, 0, 100.0)  # slice d has no match for x < d
    out = guided_filter(vol, guide, radius=2, eps=30.0).data
    real = np.concatenate([data[:, d:, d].ravel() for d in range(n)])
    for d in range(n):
        p = data[:, :, d].copy()
        p[:, :d] = real.max()  # the documented fill for "no match" entries
        ref = np.clip(_reference_guided_filter(p, guide, 2, 30.0), real.min(), real.max())
        np.testing.assert_allclose(out[:, d:, d], ref[:, d:], atol=2e-3)
        assert (out[:, :d, d] == 100.0).all()
    assert np.abs(out[:, 2:, 0] - data[:, 2:, 0]).max() > 1.0  # it does filter


def test_slices_reproduce_slices_affine_in_the_guide_without_clipping():
    # every slice of a plain stack, each a different affine function of a gray guide: q = p, even where p leaves the
    # range of the other slices (the cost-volume filter would clip; guided_filter_slices does not)
    from stereodepth.aggregate.guided_filter import guided_filter_slices

    guide = scenes.texture(30, 40).astype(np.float32)
    p = np.stack([0.5 * guide - 7.0, -2.0 * guide + 900.0, np.full_like(guide, 3.0)], axis=2)
    out = guided_filter_slices(p, guide, radius=3, eps=1e-4)
    assert out.dtype == np.float32 and out.shape == p.shape
    assert np.allclose(out, p, atol=0.05)
    assert np.array_equal(p[:, :, 2], np.full_like(guide, 3.0))  # input untouched


def test_slices_are_the_cost_volume_filter_but_for_the_clipping():
    # the same engine: each slice, as a one-disparity volume (every entry valid), gives bit for bit the stack's
    # output clipped into that slice's range
    from stereodepth.aggregate.guided_filter import guided_filter_slices

    rng = np.random.default_rng(2)
    guide = rng.uniform(0, 2, (20, 24)).astype(np.float32)
    guide[:, 12:] += 200  # a guide edge two pixels right of the slices' steps: the affine fit overshoots there
    p = np.zeros((20, 24, 3), np.float32)
    for s, step in enumerate((10, 9, 11)):
        p[:, step:, s] = 10.0
    out = guided_filter_slices(p, guide, radius=2, eps=6.5)
    for s in range(3):
        one = guided_filter(CostVolume(np.ascontiguousarray(p[:, :, s:s + 1]), 0, 99.0), guide, radius=2, eps=6.5)
        assert np.array_equal(one.data[:, :, 0], np.clip(out[:, :, s], p[:, :, s].min(), p[:, :, s].max()))
    assert (out < p.min()).any() or (out > p.max()).any()  # the unclipped filter overshoots somewhere


@pytest.mark.parametrize("kwargs, message", [
    ({"slices": np.zeros((4, 4)), "guide": np.zeros((4, 4))}, "(H, W, S)"),
    ({"slices": np.zeros((4, 4, 2)), "guide": np.zeros((5, 4))}, "guide must be"),
    ({"slices": np.zeros((4, 4, 2)), "guide": np.full((4, 4), np.nan)}, "NaN"),
    ({"slices": np.zeros((4, 4, 2)), "guide": np.zeros((4, 4)), "radius": 0}, "radius"),
    ({"slices": np.zeros((4, 4, 2)), "guide": np.zeros((4, 4)), "eps": -1.0}, "eps"),
])
def test_slices_bad_input(kwargs, message):
    from stereodepth.aggregate.guided_filter import guided_filter_slices

    kwargs = {"radius": 1, "eps": 1.0, **kwargs}
    with pytest.raises(InvalidInputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        guided_filter_slices(kwargs.pop("slices"), kwargs.pop("guide"), **kwargs)
