"""Multi-view PatchMatch on ray-cast scenes with exact depth, determinism, geometric consistency, bad input."""

import numpy as np
import pytest

from mvs_scenes import as_scene, box_sphere_scene, covisible, planes_scene
from stereodepth.errors import InvalidInputError, MemoryBudgetError
from stereodepth.mvs.patchmatch import PatchMatchParams, patchmatch_scene, patchmatch_view

FAST = PatchMatchParams(n_sources=4, best_k=2, radius=3, step=1, iterations=5, geometric_iterations=1)


def _within(r, i, depth, tol):
    m = covisible(r, i)
    rel = np.abs(depth - r.depths[i]) / r.depths[i]
    return np.mean(np.where(np.isfinite(rel), rel, 1.0)[m] < tol)


@pytest.fixture(scope="module")
def planes():
    return planes_scene(n_views=5, size=(128, 96))


def test_patchmatch_recovers_slanted_planes(planes):
    scene = as_scene(planes)
    res = patchmatch_view(scene, 2, [0, 1, 3, 4], FAST)
    assert _within(planes, 2, res.depth, 0.005) > 0.93
    assert _within(planes, 2, res.depth, 0.02) > 0.96
    # normals of the wall (upper left corner, far from the card) agree with the rendered plane within 5 degrees
    # (5.3 degrees with the checker window and 2 trials; the full settings' 5 is tested below)
    assert _wall_normal_error(planes, res) < 6
    again = patchmatch_view(scene, 2, [0, 1, 3, 4], FAST)
    np.testing.assert_array_equal(res.depth, again.depth)  # deterministic


def _wall_normal_error(r, res):
    """Median angle (degrees) between the wall's rendered normal and the normals of view 2's upper left corner."""
    wall_n = r.Rs[2] @ np.array([-0.15, 1.0, 0.0]) / np.hypot(1, 0.15)
    wall_n = -wall_n if wall_n[2] > 0 else wall_n
    corner = res.normal[5:20, 5:30].reshape(-1, 3)
    corner = corner[np.isfinite(corner).all(axis=1)]
    return np.median(np.degrees(np.arccos(np.clip(corner @ wall_n, -1, 1))))


def _window_leaves_every_source(r, i, margin):
    """Pixels of view i seen by another view but within ``margin`` px of the border in every other view."""
    z = r.depths[i]
    h, w = z.shape
    v, u = np.mgrid[0:h, 0:w].astype(float)
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(r.K).T
    X = (rays * np.where(np.isfinite(z), z, 1.0)[..., None] - r.ts[i]) @ r.Rs[i]
    inside = np.zeros(z.shape, bool)
    for j in range(len(r.Rs)):
        if j != i:
            p = (X @ r.Rs[j].T + r.ts[j]) @ r.K.T
            uu, vv = p[..., 0] / p[..., 2], p[..., 1] / p[..., 2]
            inside |= (uu >= margin) & (uu <= w - 1 - margin) & (vv >= margin) & (vv <= h - 1 - margin)
    return covisible(r, i) & ~inside


def test_patchmatch_outer_views_use_the_sources_that_see_them(planes):
    # the end views of the arc: near the image side only one or two sources see the window; the best-k mean
    # over the sources that see it keeps those pixels (0.82-0.84 when out-of-image sources counted as cost 2,
    # 0.90 when only sources that see the whole window counted)
    scene = as_scene(planes)
    for i, src in ((0, [1, 2, 3, 4]), (4, [3, 2, 1, 0])):
        depth = patchmatch_view(scene, i, src, FAST).depth
        assert _within(planes, i, depth, 0.005) > 0.93
        # where the window leaves every source, the sources that see most of it decide (0.39-0.40 without them)
        band = _window_leaves_every_source(planes, i, FAST.radius * 1.5 + 0.5)
        assert band.sum() > 1000
        rel = np.abs(depth - planes.depths[i]) / planes.depths[i]
        assert np.mean(np.where(np.isfinite(rel), rel, 1.0)[band] < 0.005) > 0.75


def test_patchmatch_scene_geometric_pass():
    r = box_sphere_scene(n_views=4, size=(80, 60))
    scene = as_scene(r)
    res = patchmatch_scene(scene, PatchMatchParams(n_sources=3, best_k=2, radius=3, step=1, iterations=4,
                                                   geometric_iterations=1))
    assert sorted(res) == [0, 1, 2, 3]
    for i in (1, 2):
        assert _within(r, i, res[i].depth, 0.02) > 0.72  # 80x60 with occluders: the 0.5 % target is on 128x96
        assert np.isnan(res[i].normal[np.isnan(res[i].depth)]).all()


def test_best_k_mean_leaves_out_unseen_and_occluded_sources():
    from stereodepth.mvs.patchmatch_cost import INVALID, OCCLUSION_GAP, UNSEEN, best_k_mean

    assert OCCLUSION_GAP == 0.3
    assert best_k_mean(np.array([0.3, 0.1, 0.25, 0.9]), 2) == pytest.approx(0.175)  # the two least
    assert best_k_mean(np.array([0.9, 0.1, 0.5, 0.8]), 2) == pytest.approx(0.1)  # 0.5 is 0.4 worse: occluded
    assert best_k_mean(np.array([0.2, 0.45, 0.5]), 3) == pytest.approx(1.15 / 3)  # 0.5 is 0.3 worse: counts
    assert best_k_mean(np.array([UNSEEN, 0.4, UNSEEN]), 2) == pytest.approx(0.4)  # only one source sees it
    assert best_k_mean(np.array([UNSEEN, UNSEEN]), 2) == INVALID


def test_shiftable_windows_fix_creases_and_occluding_edges():
    # box + sphere: a centred window across the box's edges and the ground's creases fits neither plane; one
    # shiftable-window pass judges those pixels on their own side (measured 0.900 / 0.899 without it)
    r = box_sphere_scene(n_views=5, size=(128, 96))
    scene = as_scene(r)
    # at the settings the pass was measured with: the full window, all 4 trials
    shifted = PatchMatchParams(**{**FAST.__dict__, "shifted_passes": 1, "window_pattern": "full", "trials": 4})
    for i, src in ((2, [0, 1, 3, 4]), (0, [1, 2, 3, 4])):
        res = patchmatch_view(scene, i, src, shifted)
        assert _within(r, i, res.depth, 0.005) > 0.915
        assert np.all(res.cost[np.isfinite(res.depth)] <= shifted.max_cost)


def test_patchmatch_bad_input(planes):
    scene = as_scene(planes)
    with pytest.raises(InvalidInputError, match="radius >= step"):
        patchmatch_view(scene, 2, [1], PatchMatchParams(radius=1, step=2))
    with pytest.raises(InvalidInputError, match="no source views"):
        patchmatch_view(scene, 2, [], FAST)
    with pytest.raises(InvalidInputError, match="0 < near < far"):
        patchmatch_view(scene, 2, [1], FAST, depth_range=(3, 1))
    with pytest.raises(MemoryBudgetError, match="over the"):
        patchmatch_view(scene, 2, [1], PatchMatchParams(memory_budget=1000))
    with pytest.raises(InvalidInputError, match="shifted_passes"):
        patchmatch_view(scene, 2, [1], PatchMatchParams(shifted_passes=-1))
    with pytest.raises(InvalidInputError, match="agree"):
        patchmatch_view(scene, 2, [1], PatchMatchParams(agree=float("nan")))
    with pytest.raises(InvalidInputError, match="window_pattern"):
        patchmatch_view(scene, 2, [1], PatchMatchParams(window_pattern="sparse"))
    with pytest.raises(InvalidInputError, match="trials"):
        patchmatch_view(scene, 2, [1], PatchMatchParams(trials=3))


def test_checker_window_keeps_half_the_samples_corners_and_centre():
    full = PatchMatchParams(window_pattern="full")
    checker = PatchMatchParams()
    for size, radius, n_full, n_checker in [((320, 240), 3, 49, 25), ((768, 512), 5, 36, 18)]:
        f, c = full.offsets(size), checker.offsets(size)
        assert len(f) == n_full and len(c) == n_checker
        assert {tuple(o) for o in c} <= {tuple(o) for o in f}
        assert np.abs(c).max() == radius  # the same extent
        # no two checker samples are grid neighbours along a row or column
        step = full.window(size)[1]
        pairs = {(a[0] - b[0], a[1] - b[1]) for a in c for b in c}
        assert (0, step) not in pairs and (step, 0) not in pairs
    c = {tuple(o) for o in checker.offsets((320, 240))}
    assert {(0, 0), (-3, -3), (-3, 3), (3, -3), (3, 3)} <= c


def test_full_window_and_all_trials_still_recover_planes(planes):
    # the settings before the checker window and the 2-trial refinement (benchmarks/RESULTS.md)
    scene = as_scene(planes)
    res = patchmatch_view(scene, 2, [0, 1, 3, 4], PatchMatchParams(**{**FAST.__dict__, "window_pattern": "full",
                                                                       "trials": 4}))
    assert _within(planes, 2, res.depth, 0.005) > 0.93
    assert _wall_normal_error(planes, res) < 5


def test_window_follows_the_image_size_unless_given():
    p = PatchMatchParams()
    assert p.window((768, 512)) == (5, 2)  # fountain-P11 at half size
    assert p.window((320, 240)) == (3, 1)  # the Middlebury rings at half size
    assert p.window((128, 96)) == (2, 1) and p.window((3000, 2000)) == (5, 2)  # clipped to 2..5
    assert PatchMatchParams(radius=4, step=1).window((320, 240)) == (4, 1)
    assert PatchMatchParams(step=3).window((320, 240)) == (3, 3)
    with pytest.raises(InvalidInputError, match="radius >= step"):
        PatchMatchParams(radius=2, step=3).check()
