"""Coarse-to-fine multi-view PatchMatch (mvs/coarse_to_fine.py): exact plane upsampling, one level = the passes
as before, two levels recover the planes scene, run to run identical, bad input."""

import numpy as np
import pytest

from mvs_scenes import as_scene, covisible, planes_scene
from stereodepth.errors import InvalidInputError
from stereodepth.mvs.coarse_to_fine import level_scale, upsample_planes
from stereodepth.mvs.maps import DepthNormal
from stereodepth.mvs.patchmatch import PatchMatchParams, patchmatch_scene, patchmatch_view
from stereodepth.mvs.view_selection import select_source_views

P = PatchMatchParams(n_sources=4, best_k=2, iterations=4, geometric_iterations=1)


@pytest.fixture(scope="module")
def planes():
    return planes_scene(n_views=5, size=(128, 96))


def _plane_depth(view, n, d):
    """z-depth of the plane n . X + d = 0 (camera frame) at every pixel of ``view``."""
    w, h = view.size
    v, u = np.mgrid[0:h, 0:w].astype(float)
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(view.K).T
    return -d / (rays @ n)


def test_upsampled_planes_are_exact_on_a_slanted_plane(planes):
    fine = as_scene(planes).views[2]
    coarse = fine.scaled(0.5)
    n = np.array([0.3, -0.2, -1.0]) / np.linalg.norm([0.3, -0.2, -1.0])
    d = 4.0
    maps = DepthNormal(_plane_depth(coarse, n, d).astype(np.float32), np.broadcast_to(n, (48, 64, 3)).astype(
        np.float32), np.zeros((48, 64), np.float32), [1])
    up = upsample_planes(coarse, fine, maps)
    want = _plane_depth(fine, n, d)
    assert up.depth.shape == (96, 128) and up.normal.shape == (96, 128, 3)
    np.testing.assert_allclose(up.depth, want, rtol=1e-5)  # the nearest depth alone is up to 0.2 % off
    assert np.abs(maps.depth[np.arange(96) // 2][:, np.arange(128) // 2] / want - 1).max() > 1e-3
    np.testing.assert_allclose(up.normal, np.broadcast_to(n, (96, 128, 3)), rtol=1e-6)
    assert up.sources == [1]
    nan = DepthNormal(np.full((48, 64), np.nan, np.float32), maps.normal, maps.cost, [1])
    assert np.isnan(upsample_planes(coarse, fine, nan).depth).all()
    assert level_scale(3, 0) == 0.25 and level_scale(3, 2) == 1.0


def test_one_level_runs_the_passes_as_before(planes):
    # levels=1 is the photometric pass (unfiltered) then the geometric pass against the filtered first maps
    scene = as_scene(planes)
    res = patchmatch_scene(scene, P, views=[1, 2, 3])
    srcs = {i: select_source_views(scene, i, 4) for i in (1, 2, 3)}
    first = {i: patchmatch_view(scene, i, srcs[i], P, unfiltered=True) for i in (1, 2, 3)}
    for i in (1, 2, 3):
        depths = {s: (np.where(first[s].cost <= P.max_cost, first[s].depth, np.nan) if s in first else
                      np.full((96, 128), np.nan, np.float32)) for s in srcs[i]}
        want = patchmatch_view(scene, i, srcs[i], P, source_depths=depths, init=first[i])
        np.testing.assert_array_equal(res[i].depth, want.depth)
        np.testing.assert_array_equal(res[i].normal, want.normal)


def test_two_levels_recover_the_planes_run_to_run_identical(planes):
    scene = as_scene(planes)
    two = PatchMatchParams(**{**P.__dict__, "levels": 2})
    res = patchmatch_scene(scene, two, views=[1, 2, 3])
    one = patchmatch_scene(scene, P, views=[1, 2, 3])
    for i in (1, 2, 3):
        m = covisible(planes, i)
        rel = np.abs(res[i].depth - planes.depths[i]) / planes.depths[i]
        # measured 0.90-0.94 over all five views (one level 0.91-0.95); the coarse maps alone, upsampled (a stub
        # fine level), 0.74-0.78
        assert np.mean(np.where(np.isfinite(rel), rel, 1.0)[m] < 0.005) > 0.88
        assert not np.array_equal(res[i].depth, one[i].depth, equal_nan=True)
    again = patchmatch_scene(scene, two, views=[1, 2, 3])
    for i in (1, 2, 3):
        np.testing.assert_array_equal(res[i].depth, again[i].depth)
        np.testing.assert_array_equal(res[i].normal, again[i].normal)


def test_coarse_to_fine_bad_input(planes):
    scene = as_scene(planes)
    with pytest.raises(InvalidInputError, match="levels >= 1"):
        patchmatch_view(scene, 2, [1], PatchMatchParams(levels=0))
    with pytest.raises(InvalidInputError, match="fine_iterations"):
        PatchMatchParams(levels=2, fine_iterations=0, fine_geometric_iterations=0).check()
    with pytest.raises(InvalidInputError, match="fine_geometric_iterations >= 0"):
        PatchMatchParams(fine_iterations=-1).check()


def test_levels_default_follows_the_view_size(planes):
    scene = as_scene(planes)  # 128x96
    p = PatchMatchParams()
    assert p.level_count(scene) == 1 and p.level_count(scene.scaled(4)) == 1  # 512x384: shorter side < 512
    assert p.level_count(scene.scaled(6)) == 3  # 768x576
    assert PatchMatchParams(levels=3).level_count(scene) == 3
    # passes reported per view: photometric + geometric, then the fine photometric (and geometric) ones
    assert p.passes(1) == 2 and p.passes(2) == 3 and p.passes(3) == 4
    assert PatchMatchParams(fine_geometric_iterations=1).passes(2) == 4
    assert PatchMatchParams(geometric_iterations=0).passes(1) == 1
