"""Source-view selection where the sparse points cover only part of the reference: known answers by construction."""

import numpy as np
import pytest

from stereodepth.errors import InvalidInputError
from stereodepth.geometry.camera import Camera
from stereodepth.mvs import Scene, View
from stereodepth.mvs.view_selection import sample_points, select_source_views

K = np.array([[100.0, 0, 49.5], [0, 100.0, 39.5], [0, 0, 1]])
SIZE = (100, 80)


def _scene(flat_left: bool = False, with_points: bool = True) -> Scene:
    """A plane Z = 10 seen by the reference (centre at the origin, looking along +Z; it sees X in [-4.95, 4.95]),
    three views at X = 8 that see only its right edge (X >= 3.05), and one at X = -3 that sees only its left
    part (X <= 1.95). The sparse points lie on the plane at X in [3.6, 4.9]: none of them is in view 4's image."""
    rng = np.random.default_rng(0)
    centres = [(0, 0, 0), (8, -1, 0), (8, 0, 0), (8, 1, 0), (-3, 0, 0)]
    views = []
    for i, c in enumerate(centres):
        pixels = rng.integers(0, 256, (SIZE[1], SIZE[0], 3), dtype=np.uint8)
        if i == 0 and flat_left:
            pixels[:, :70] = 0  # the part only view 4 sees has no texture
        views.append(View(f"{i}.png", Camera(K, size=SIZE), np.eye(3), -np.asarray(c, float), pixels=pixels))
    x, y = np.meshgrid(np.linspace(3.6, 4.9, 8), np.linspace(-3.5, 3.5, 20))
    points = np.stack([x.ravel(), y.ravel(), np.full(x.size, 10.0)], axis=1)
    return Scene(tuple(views), points=points if with_points else None,
                 depth_range=None if with_points else (9.0, 11.0))


def test_the_one_view_of_the_part_without_sparse_points_is_picked():
    scene = _scene()
    chosen = select_source_views(scene, 0, k=2)
    # the only view of the rest of the image (most of it) and one of the three views of the covered right edge
    # (before, the points alone were scored, view 4 saw none of them and both picks were views of the right edge)
    assert chosen[0] == 4 and chosen[1] in (1, 2, 3)
    assert select_source_views(scene, 0, k=2) == chosen  # deterministic


def test_an_uncovered_part_without_texture_does_not_count():
    chosen = select_source_views(_scene(flat_left=True), 0, k=2)
    assert 4 not in chosen and set(chosen) <= {1, 2, 3}


def test_sample_weights_give_every_cell_with_texture_one():
    scene = _scene()
    X, weight = sample_points(scene, 0)
    sparse = weight[:len(scene.points)]
    np.testing.assert_array_equal(X[:len(scene.points)], scene.points)  # every point is inside the reference
    grid = weight[len(scene.points):]
    np.testing.assert_allclose(grid, 1 / 3)  # 3 depths per uncovered cell
    covered_cells = round(sparse.sum())
    assert np.isclose(sparse.sum(), covered_cells) and 0 < covered_cells < 24 * 24
    assert len(grid) == 3 * (24 * 24 - covered_cells)  # random pixels: every uncovered cell has texture
    # without sparse points: the grid of 24 x 24 pixels at 3 depths, weight 1 each (the choice before this change)
    X, weight = sample_points(_scene(with_points=False), 0)
    assert len(X) == 3 * 24 * 24 and (weight == 1).all()


def test_a_reference_with_too_few_points_and_no_range_says_so():
    scene = _scene()
    few = Scene(scene.views, points=scene.points[:2])
    with pytest.raises(InvalidInputError, match="fewer than 3 sparse points"):
        select_source_views(few, 0)
