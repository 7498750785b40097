"""PatchMatch Stereo (slanted planes) and its plane-based fill / weighted median, on scenes with exact disparity."""

import numpy as np
import pytest
from scenes import render, steps, texture

from stereodepth import match
from stereodepth.errors import InvalidInputError, StereoDepthError
from stereodepth.optimize.patchmatch_stereo import patchmatch_planes, plane_disparity
from stereodepth.refine.patchmatch_refinement import patchmatch_stereo
from stereodepth.refine.plane_fill import fill_from_planes, weighted_median

FAST = dict(radius=4, stride=1, iterations=3)


def _slanted_pair(a=0.06, b=-0.04, c=9.0, h=56, w=88):
    right = texture(h, w, seed=5, colour=True, smooth=1.0)
    y, x = np.mgrid[0:h, 0:w]
    disp = (a * x + b * y + c).astype(np.float32)
    left = np.stack([render(right[:, :, k], disp) for k in range(3)], axis=2)
    return left, right, disp


def test_slanted_plane_recovered_subpixel():
    left, right, disp = _slanted_pair()
    res = patchmatch_planes(left, right, 20, 0, **FAST)
    est = res.disparity("left")
    core = np.zeros(disp.shape, bool)
    core[8:-8, 20:-8] = True  # away from the left band (x - d < 0) and the border
    err = np.abs(est - disp)[core]
    assert np.median(err) < 0.1
    assert np.mean(err < 0.5) > 0.95
    # the slopes themselves, at the median
    assert abs(np.median(res.left[:, :, 0][core]) - 0.06) < 0.01
    assert abs(np.median(res.left[:, :, 1][core]) + 0.04) < 0.01
    # and the right view's planes describe the same surface: d_R(x - d) = d
    xr = np.round(np.arange(88)[None, :] - est).astype(int)
    dr = res.disparity("right")
    rows = np.arange(56)[:, None].repeat(88, 1)
    ok = core & (xr >= 0)
    assert np.median(np.abs(dr[rows[ok], xr[ok]] - est[ok])) < 0.2


def test_fronto_parallel_steps():
    sc = steps(levels=(4, 10, 16))
    est = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0, dense=True, **FAST)
    assert est.dtype == np.float32 and not np.isnan(est).any()
    gt = sc.disparity
    edge = np.zeros(gt.shape, bool)
    jumps = np.nonzero(np.diff(gt[0]))[0]
    for j in jumps:
        edge[:, max(0, j - 5):j + 6] = True
    core = ~edge
    core[:, :20] = False
    core[:4], core[-4:] = False, False
    assert np.mean(np.abs(est - gt)[core] < 0.5) > 0.95


def test_left_right_check_marks_occlusions_nan():
    sc = steps(levels=(4, 16))
    est = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0, **FAST)
    # the background band right of the 4 -> 16 step is hidden in the right view: invalid there, valid elsewhere
    assert np.isnan(est).mean() > 0.02
    assert np.isnan(est[:, 60:]).mean() < 0.1


def test_deterministic_and_seed_matters():
    left, right, _ = _slanted_pair(h=32, w=48)
    a = patchmatch_planes(left, right, 20, **FAST)
    b = patchmatch_planes(left, right, 20, **FAST)
    assert np.array_equal(a.left, b.left) and np.array_equal(a.right, b.right)
    c = patchmatch_planes(left, right, 20, seed=1, radius=4, stride=1, iterations=0)
    assert not np.array_equal(a.left, c.left)


def test_paper_cost_and_census_alone_also_work():
    left, right, disp = _slanted_pair()
    est = patchmatch_planes(left, right, 20, ad_weight=1.0, census_weight=0.0, **FAST).disparity()
    assert np.median(np.abs(est - disp)[8:-8, 20:-8]) < 0.05
    est = patchmatch_planes(left, right, 20, ad_weight=0.0, census_weight=1.0, **FAST).disparity()
    assert np.median(np.abs(est - disp)[8:-8, 20:-8]) < 0.35  # census alone: integer-like, but close


def test_ncc_cost_recovers_the_slanted_plane_under_a_gain_and_offset():
    # the multi-view cost for one source (cost/plane_window.py) under the two-view schedule; NCC ignores a gain
    # and offset of the right view
    left, right, disp = _slanted_pair()
    core = (slice(8, -8), slice(20, -8))
    for other in (right, np.clip(0.7 * right + 30, 0, 255).astype(right.dtype)):
        res = patchmatch_planes(left, other, 20, cost="ncc", **FAST)
        err = np.abs(res.disparity() - disp)[core]
        assert np.median(err) < 0.05 and np.mean(err < 0.5) > 0.95
        assert abs(np.median(res.left[core][:, :, 0]) - 0.06) < 0.01
        assert abs(np.median(res.left[core][:, :, 1]) + 0.04) < 0.01
    # the starting guess (no iteration) is far from it
    start = patchmatch_planes(left, right, 20, cost="ncc", **{**FAST, "iterations": 0}).disparity()
    assert np.median(np.abs(start - disp)[core]) > 1.0


def test_inputs_untouched():
    left, right, _ = _slanted_pair(h=24, w=40)
    l0, r0 = left.copy(), right.copy()
    patchmatch_stereo(left, right, 16, dense=True, radius=2, iterations=1)
    assert np.array_equal(left, l0) and np.array_equal(right, r0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(radius=0), "radius"), (dict(stride=0), "stride"), (dict(iterations=-1), "iterations"),
    (dict(gamma=0.0), "gamma"), (dict(alpha=1.5), "alpha"), (dict(max_slope=-1.0), "max_slope"),
    (dict(ad_weight=0.0, census_weight=0.0), "weight"), (dict(cost="zncc"), "cost must be one of support, ncc"),
])
def test_bad_parameters(kwargs, match):
    left, right, _ = _slanted_pair(h=24, w=40)
    with pytest.raises(InvalidInputError, match=match):
        patchmatch_planes(left, right, 16, **kwargs)


def test_bad_pair_and_range():
    left, right, _ = _slanted_pair(h=24, w=40)
    with pytest.raises(StereoDepthError):
        patchmatch_stereo(left, right[:, :-1], 16)
    with pytest.raises(StereoDepthError):
        patchmatch_stereo(left, right, 4, 10)


def test_memory_budget():
    left, right, _ = _slanted_pair(h=24, w=40)
    with pytest.raises(StereoDepthError, match="budget"):
        patchmatch_planes(left, right, 16, memory_budget=1000)


def test_fill_from_planes_takes_the_lower_plane():
    disp = np.full((1, 7), np.nan, np.float32)
    disp[0, 0], disp[0, 6] = 10.0, 3.0
    planes = np.zeros((1, 7, 3))
    planes[0, 0] = (0.0, 0.0, 10.0)
    planes[0, 6] = (0.5, 0.0, 0.0)  # d = 0.5 x: 3.0 at x = 6, extrapolated 0.5 x to the left
    out = fill_from_planes(disp, planes)
    assert np.allclose(out[0], [10.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0])
    assert np.isnan(disp[0, 1])  # input untouched
    one_side = np.array([[np.nan, np.nan, 2.0]], np.float32)
    assert np.allclose(fill_from_planes(one_side, np.tile([0.0, 0.0, 2.0], (1, 3, 1))), 2.0)
    with pytest.raises(InvalidInputError):
        fill_from_planes(disp, planes[:, :3])


def test_weighted_median_follows_the_colour_edge():
    img = np.zeros((9, 9), np.float32)
    img[:, 3:] = 200.0
    disp = np.where(np.arange(9)[None, :] < 3, 4.0, 12.0).astype(np.float32).repeat(9, 0)
    disp[4, 2] = 12.0  # a wrong value on the dark side, next to the edge
    mask = np.zeros((9, 9), bool)
    mask[4, 2] = True
    out = weighted_median(disp, img, mask, radius=4, gamma=10.0)
    assert out[4, 2] == 4.0
    assert np.median(disp[0:9, 0:7]) == 12.0  # what the plain median of the same window gives
    assert np.array_equal(out[~mask], disp[~mask])


def _weighted_median_by_sorting(disp, image, mask, radius, gamma):
    # the definition, written out: sort the window's valid values, the first whose running weight reaches half
    img = image[:, :, None] if image.ndim == 2 else image
    h, w = disp.shape
    out = disp.copy()
    for y, x in zip(*np.nonzero(mask)):
        win = (slice(max(0, y - radius), y + radius + 1), slice(max(0, x - radius), x + radius + 1))
        vals = disp[win].ravel().astype(np.float64)
        dist = np.abs(img[win].astype(np.float64) - img[y, x]).sum(-1).ravel()
        ok = ~np.isnan(vals)
        if ok.any():
            wts = np.exp(-np.floor(dist[ok]) / gamma)
            order = np.argsort(vals[ok], kind="stable")
            out[y, x] = vals[ok][order][np.searchsorted(np.cumsum(wts[order]), 0.5 * wts.sum())]
    return out


def test_weighted_median_hand_values():
    flat = np.zeros((1, 5), np.float32)  # one colour: every weight is 1
    disp = np.array([[1.0, 2.0, 3.0, 4.0, np.nan]], np.float32)
    mask = np.array([[False, False, False, False, True]])
    assert weighted_median(disp, flat, mask, radius=4)[0, 4] == 2.0  # half of 4 reached at 2 (np.median: 2.5)
    ties = np.array([[5.0, 9.0, 5.0, 1.0, 0.0]], np.float32)  # 1, 5, 5, 9 (+ 0 itself): weight 2.5 reached at 5
    assert weighted_median(ties, flat, np.ones((1, 5), bool), radius=4)[0, 4] == 5.0
    pair = np.array([[7.0, 3.0]], np.float32)  # exactly half at the lower value: the lower one
    assert np.array_equal(weighted_median(pair, flat[:, :2], np.ones((1, 2), bool), radius=1)[0], [3.0, 3.0])
    # weights: the pixel's own colour 0 (weight 1) beside colour 10 (weight e^-1 at gamma 10) at the larger values
    img = np.array([[0.0, 0.0, 0.0, 10.0, 10.0, 10.0, 10.0]], np.float32)
    disp = np.array([[np.nan, 1.0, 1.0, 4.0, 5.0, 6.0, 7.0]], np.float32)
    # values 1, 1 (w 1), 4 .. 7 (w e^-1 each): total 2 + 4/e = 3.47, half 1.74, reached at 1 (unweighted: at 4)
    first = np.zeros((1, 7), bool)
    first[0, 0] = True
    assert weighted_median(disp, img, first, radius=6)[0, 0] == 1.0
    alone = np.array([[np.nan, np.nan]], np.float32)  # no valid value in the window: the pixel keeps its own
    assert np.isnan(weighted_median(alone, flat[:, :2], np.ones((1, 2), bool), radius=1)).all()


@pytest.mark.parametrize("seed", range(6))
def test_weighted_median_matches_the_sorting_definition(seed):
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(8, 40)), int(rng.integers(8, 40))
    levels = 4 if seed % 2 else 10_000  # many ties, or nearly none
    disp = (rng.integers(0, levels, (h, w)) * 0.25).astype(np.float32)
    disp[rng.random((h, w)) < 0.3] = np.nan
    image = rng.uniform(0, 255, (h, w, 3)).astype(np.float32)  # continuous colours: no two sums are equal
    mask = np.zeros((h, w), bool)
    mask[: h // 2, : w // 3] = True  # a cluster, the way occlusions come
    mask |= rng.random((h, w)) < 0.2
    radius = int(rng.integers(1, 6))
    out = weighted_median(disp, image, mask, radius=radius, gamma=10.0)
    assert np.array_equal(out, _weighted_median_by_sorting(disp, image, mask, radius, 10.0), equal_nan=True)
    assert not np.array_equal(out, disp, equal_nan=True)  # a stub that returns its input fails here


@pytest.mark.parametrize("kwargs, match", [({"radius": 0}, "radius"), ({"radius": 2.5}, "radius"),
                                           ({"gamma": 0.0}, "gamma"), ({"gamma": float("nan")}, "gamma")])
def test_weighted_median_refuses_bad_settings(kwargs, match):
    disp = np.zeros((4, 4), np.float32)
    with pytest.raises(InvalidInputError, match=match):
        weighted_median(disp, np.zeros((4, 4)), np.ones((4, 4), bool), **kwargs)
    with pytest.raises(InvalidInputError, match="differ in size"):
        weighted_median(disp, np.zeros((4, 5)), np.ones((4, 4), bool))


def test_plane_disparity():
    planes = np.zeros((2, 3, 3))
    planes[..., 0], planes[..., 1], planes[..., 2] = 1.0, 2.0, 3.0
    assert np.array_equal(plane_disparity(planes), np.array([[3, 4, 5], [5, 6, 7]], np.float32))


def test_slanted_preset_runs_patchmatch_through_the_pipeline():
    import stereodepth
    from stereodepth import Pipeline
    from stereodepth.pipeline import PRESETS

    sc = steps(levels=(4, 10, 16))
    via_preset = stereodepth.match(sc.left, sc.right, sc.max_disparity, 0, preset="slanted", dense=True)
    left, right = sc.left.astype(np.float32), sc.right.astype(np.float32)
    settings = dict(PRESETS["slanted"]["optimizer"])
    assert settings.pop("method") == "patchmatch" and settings.pop("fallback_preset") == "accurate"
    direct = patchmatch_stereo(left, right, sc.max_disparity, 0, dense=True, **settings,
                               fallback=stereodepth.match(left, right, sc.max_disparity, 0, preset="accurate"))
    assert np.array_equal(via_preset, direct)
    pipe = Pipeline.from_toml(Pipeline.preset("slanted").to_toml())  # the configuration round-trips
    assert pipe.optimizer.method == "patchmatch" and pipe.optimizer.params["radius"] == settings["radius"]
    with pytest.raises(StereoDepthError, match="no parameter"):
        Pipeline.from_dict({"optimizer": {"method": "patchmatch", "window": 3},
                            "refinement": {"left_right_check": False}})


@pytest.mark.parametrize("scale", [0.0, -5.0, float("nan")])
def test_bad_segment_scale_is_refused_before_any_work(scale, monkeypatch):
    import stereodepth.optimize.patchmatch_stereo as pm
    import stereodepth.refine.patchmatch_refinement as pr
    from stereodepth import Pipeline

    def fail(*a, **k):
        raise AssertionError("PatchMatch ran")

    monkeypatch.setattr(pm, "patchmatch_planes", fail)
    monkeypatch.setattr(pr, "patchmatch_planes", fail)
    left, right, _ = _slanted_pair(h=24, w=40)
    with pytest.raises(InvalidInputError, match="segment_scale"):
        pr.patchmatch_stereo(left, right, 16, dense=True, segment_scale=scale)
    pipe = Pipeline.preset("slanted")
    pipe.optimizer.params["segment_scale"] = scale
    with pytest.raises(InvalidInputError, match="segment_scale"):
        pipe.run(left, right, 16, dense=True)


def test_segment_scale_routes_the_failures_through_the_segment_fill(monkeypatch):
    import stereodepth.refine.segment_planes as sp

    calls = []

    def marked(disp, image, *, scale):
        calls.append(scale)
        return np.where(np.isnan(disp), 15.0, disp).astype(np.float32)

    monkeypatch.setattr(sp, "segment_plane_fill", marked)
    sc = steps(levels=(4, 10, 16))
    kw = dict(dense=True, radius=3, stride=1, iterations=1, left_right_max_diff=0.15, median_radius=1)
    plain = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0, **kw)
    checked = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0, **{**kw, "dense": False})
    routed = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0, segment_scale=42.0, **kw)
    assert calls == [42.0]
    failed = np.isnan(checked)
    assert failed.any()
    assert np.array_equal(routed[~failed], plain[~failed])
    assert np.median(routed[failed]) == 15.0 and np.median(plain[failed]) != 15.0


@pytest.mark.parametrize("name, message", [("nonesuch", "preset name"), ("slanted", "runs PatchMatch itself"),
                                           (3, "preset name")])
def test_bad_fallback_preset_is_refused_before_any_work(name, message, monkeypatch):
    import stereodepth.optimize.patchmatch_stereo as pm
    from stereodepth import Pipeline

    def fail(*a, **k):
        raise AssertionError("PatchMatch ran")

    monkeypatch.setattr(pm, "patchmatch_planes", fail)
    left, right, _ = _slanted_pair(h=24, w=40)
    pipe = Pipeline.preset("slanted")
    pipe.optimizer.params["fallback_preset"] = name
    with pytest.raises(InvalidInputError, match=message):
        pipe.run(left, right, 16, dense=True)


def test_a_fallback_of_the_wrong_shape_is_refused_before_any_work(monkeypatch):
    import stereodepth.refine.patchmatch_refinement as pr

    monkeypatch.setattr(pr, "patchmatch_planes", lambda *a, **k: pytest.fail("PatchMatch ran"))
    left, right, _ = _slanted_pair(h=24, w=40)
    with pytest.raises(InvalidInputError, match="fallback disparity"):
        pr.patchmatch_stereo(left, right, 16, dense=True, fallback=np.zeros((24, 39), np.float32))


def test_fallback_fills_the_failures_where_it_has_a_value(monkeypatch):
    sc = steps(levels=(4, 10, 16))
    import stereodepth.refine.plane_fill as plane_fill

    monkeypatch.setattr(plane_fill, "weighted_median", lambda disp, image, mask, radius, gamma: disp)  # off
    kw = dict(radius=3, stride=1, iterations=1, left_right_max_diff=0.15)
    checked = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0, **kw)
    failed = np.isnan(checked)
    assert failed.any() and (~failed).any()
    h, w = checked.shape
    other = np.full((h, w), 12.5, np.float32)
    other[:, : w // 2] = np.nan  # the fallback has no value on the left half
    plain = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0, dense=True, **kw)
    fused = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0, dense=True, fallback=other, **kw)
    has = np.isfinite(other)
    assert np.array_equal(fused[~failed], checked[~failed])  # PatchMatch's checked planes stay first
    assert np.all(fused[failed & has] == 12.5)
    assert np.array_equal(fused[failed & ~has], plain[failed & ~has])  # the fills take the rest
    assert not np.any(plain[failed & has] == 12.5)


def test_the_pipeline_computes_the_fallback_preset_and_hands_it_to_the_refinement(monkeypatch):
    import stereodepth.pipeline as pipeline
    from stereodepth import Pipeline

    sc = steps(levels=(4, 10, 16))
    other = np.full(sc.left.shape[:2], 12.5, np.float32)
    calls = []

    def marked(left, right, max_d, min_d, *, preset, memory_budget=None):
        calls.append(preset)
        return other

    monkeypatch.setattr(pipeline, "match", marked)
    pipe = Pipeline.preset("slanted")
    pipe.optimizer.params.update(radius=3, stride=1, iterations=1, segment_scale=None)
    params = {k: v for k, v in pipe.optimizer.params.items() if k != "fallback_preset"}
    left, right = sc.left.astype(np.float32), sc.right.astype(np.float32)
    np.testing.assert_array_equal(pipe.run(sc.left, sc.right, sc.max_disparity, dense=False),
                                  patchmatch_stereo(left, right, sc.max_disparity, 0, **params))
    assert calls == []  # a sparse map needs no fallback
    fused = pipe.run(sc.left, sc.right, sc.max_disparity, dense=True)
    assert calls == ["accurate"]
    assert np.array_equal(fused, patchmatch_stereo(left, right, sc.max_disparity, 0, dense=True, fallback=other,
                                                   **params))


def test_fallback_preset_on_a_real_matcher_helps_where_patchmatch_fails():
    # a narrow window and one iteration leave failures; the accurate preset's SGM has most of them right
    sc = steps(levels=(4, 10, 16))
    kw = dict(dense=True, radius=2, stride=1, iterations=1, left_right_max_diff=0.15, median_radius=1)
    checked = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0, **{**kw, "dense": False})
    failed = np.isnan(checked) & np.isfinite(sc.disparity)
    plain = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0, **kw)
    fused = patchmatch_stereo(sc.left, sc.right, sc.max_disparity, 0,
                              fallback=match(sc.left, sc.right, sc.max_disparity, 0, preset="accurate"), **kw)
    bad = lambda d: np.mean(np.abs(d[failed] - sc.disparity[failed]) > 1)  # noqa: E731
    assert failed.sum() > 50
    assert bad(fused) < bad(plain) and bad(fused) < 0.2
