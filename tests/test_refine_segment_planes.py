"""Segment-based plane fill: robust per-segment plane fits and the fill of invalid pixels, on exact planes."""

import numpy as np
import pytest

from stereodepth.errors import InvalidInputError
from stereodepth.refine.plane_fill import fill_from_planes
from stereodepth.refine.segment_planes import fit_segment_planes, segment_plane_fill, segments

H, W = 48, 80
YY, XX = np.mgrid[0:H, 0:W].astype(np.float64)
PLANE_A = (0.05, 0.02, 10.0)  # the left part of the image
PLANE_B = (0.0, 0.0, 30.0)  # a fronto-parallel box in front, at columns 40..79


def _scene():
    image = np.zeros((H, W, 3), np.uint8)
    image[:, :40] = (200, 60, 40)
    image[:, 40:] = (30, 90, 210)
    disp = np.where(XX < 40, PLANE_A[0] * XX + PLANE_A[1] * YY + PLANE_A[2], PLANE_B[2]).astype(np.float32)
    return image, disp


def test_segments_follow_the_colour_regions():
    image, _ = _scene()
    labels = segments(image, scale=60.0)
    assert len(np.unique(labels)) == 2
    assert len(np.unique(labels[:, :40])) == 1 and len(np.unique(labels[:, 40:])) == 1


def test_fit_recovers_planes_despite_outliers():
    labels = (XX >= 40).astype(np.int64)
    disp = np.where(XX < 40, PLANE_A[0] * XX + PLANE_A[1] * YY + PLANE_A[2], 30.0 - 0.1 * YY)
    rng = np.random.default_rng(0)
    wild = rng.random((H, W)) < 0.15
    disp = np.where(wild, disp + rng.uniform(5, 20, (H, W)), disp)
    disp[rng.random((H, W)) < 0.2] = np.nan
    planes, inliers = fit_segment_planes(labels, disp, trim=1.0, iterations=4)
    np.testing.assert_allclose(planes[0], PLANE_A, atol=1e-6)
    np.testing.assert_allclose(planes[1], (0.0, -0.1, 30.0), atol=1e-6)
    expected = [np.sum(np.isfinite(disp) & ~wild & (labels == k)) for k in (0, 1)]
    assert list(inliers) == expected
    # one plain least-squares fit is pulled away by the outliers: the trimming is what gets it right
    loose, _ = fit_segment_planes(labels, disp, iterations=1)
    assert abs(loose[0, 2] - PLANE_A[2]) > 0.5


def test_one_fit_is_the_least_squares_plane_of_each_segment():
    rng = np.random.default_rng(3)
    labels = rng.integers(0, 5, (H, W)).astype(np.int64)
    labels[:, :2] = 5  # a thin segment: two columns
    disp = rng.normal(20.0, 4.0, (H, W))
    disp[rng.random((H, W)) < 0.3] = np.nan
    planes, inliers = fit_segment_planes(labels, disp.astype(np.float32), iterations=1)
    for k in range(6):
        ok = (labels == k) & np.isfinite(disp)
        a = np.stack([XX[ok], YY[ok], np.ones(ok.sum())], axis=1)
        expected = np.linalg.lstsq(a, disp[ok].astype(np.float32).astype(np.float64), rcond=None)[0]
        np.testing.assert_allclose(planes[k], expected, rtol=1e-5, atol=1e-5)
        assert inliers[k] == ok.sum()
    few = labels.copy()
    few[0, 0] = 6  # a segment of one pixel: no plane
    planes, inliers = fit_segment_planes(few, disp, iterations=2)
    assert np.isnan(planes[6]).all() and inliers[6] <= 1
    assert np.isfinite(planes[:6]).all()


def test_fill_extrapolates_the_segment_plane_where_the_row_fill_cannot():
    image, disp = _scene()
    holed = disp.copy()
    holed[10:30, 25:40] = np.nan  # the right edge of segment A, next to the box
    holed[:, 0:3] = np.nan
    out = segment_plane_fill(holed, image, scale=60.0)
    hole = np.isnan(holed)
    np.testing.assert_allclose(out[hole], disp[hole], atol=1e-4)
    assert np.array_equal(out[~hole], holed[~hole])
    # the paper's row fill takes the lower of the two row neighbours' planes: plane A extrapolated, which is
    # right here only because the box is in front; make the box the background and it goes wrong
    behind = np.where(XX < 40, disp, 5.0).astype(np.float32)
    holed_b = behind.copy()
    holed_b[10:30, 25:40] = np.nan
    planes = np.zeros((H, W, 3))
    planes[..., 2] = np.nan_to_num(holed_b)
    planes[:, :40] = PLANE_A
    row = fill_from_planes(holed_b, planes)
    seg = segment_plane_fill(holed_b, image, scale=60.0)
    gap = np.isnan(holed_b)
    assert np.abs(row[gap] - behind[gap]).min() > 5
    np.testing.assert_allclose(seg[gap], behind[gap], atol=1e-4)


def test_untrusted_segments_stay_invalid():
    image, disp = _scene()
    holed = disp.copy()
    holed[:, 40:] = np.nan
    holed[0, 40:60] = 30.0  # 20 valid pixels: under min_inliers
    out = segment_plane_fill(holed, image, scale=60.0, min_inliers=50)
    assert np.isnan(out[1:, 40:]).all() and np.isnan(out[0, 60:]).all()
    # and a segment whose inliers are under min_share of its area
    out = segment_plane_fill(holed, image, scale=60.0, min_inliers=10, min_share=0.05)
    assert np.isnan(out[1:, 40:]).all()
    out = segment_plane_fill(holed, image, scale=60.0, min_inliers=10, min_share=0.0)
    np.testing.assert_allclose(out[:, 40:], 30.0, atol=1e-4)


@pytest.mark.parametrize("kwargs, match", [({"scale": 0.0}, "scale"), ({"min_share": 1.5}, "min_share"),
                                           ({"trim": 0.0}, "trim"), ({"min_inliers": 2}, "min_inliers")])
def test_bad_settings_are_refused(kwargs, match):
    image, disp = _scene()
    disp[5:9, 5:9] = np.nan
    before = disp.copy()
    with pytest.raises(InvalidInputError, match=match):
        segment_plane_fill(disp, image, **kwargs)
    assert np.array_equal(disp, before, equal_nan=True)


def test_size_mismatch_is_refused():
    image, disp = _scene()
    with pytest.raises(InvalidInputError, match="differ in size"):
        segment_plane_fill(disp[:, :-1], image)
    with pytest.raises(InvalidInputError, match="2-D"):
        segment_plane_fill(disp[..., None], image)
