"""Photometric stereo: exact normals on rendered Lambertian scenes, chrome-sphere calibration, bad input, DiLiGenT."""

import numpy as np
import pytest

from stereodepth.active import photometric as ps
from stereodepth.active.chrome_sphere import calibrate_lights
from stereodepth.active.lights import check_lights
from stereodepth.geometry.normals import angular_error, mean_angular_error, normals_to_rgb
from stereodepth.active.render import chrome_sphere_image, lambertian_images, plane_normals, sphere_normals
from stereodepth.errors import InvalidInputError


def _lights(n=12, seed=0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0.1, 0.7, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), -np.cos(theta)], axis=1)


def test_least_squares_recovers_sphere_and_albedo():
    n, m = sphere_normals((48, 56), radius=20)
    L = _lights()
    albedo = np.linspace(0.3, 0.9, 56)[None, :] * np.ones((48, 1))
    imgs = lambertian_images(n, L, albedo)
    lit = m & (np.nan_to_num(n) @ L.T > 0).all(axis=2)   # no attached shadow: the linear model is exact
    res = ps.least_squares(imgs, L, lit)
    assert res.normals.dtype == np.float32 and res.normals.shape == (48, 56, 3)
    assert np.nanmax(angular_error(res.normals, n, lit)) < 0.05   # float32 output: acos resolution
    assert np.allclose(res.albedo[lit], albedo[lit], atol=1e-5)
    assert np.isnan(res.normals[~lit]).all()


def test_robust_ignores_shadows_and_highlights_that_bias_least_squares():
    n, m = plane_normals((8, 8), (0.3, -0.2, -1.0))
    L = _lights(24, seed=3)
    imgs = lambertian_images(n, L)
    imgs[0] += 0.8                                       # a highlight in one image
    imgs[1] = 0.0                                        # a cast shadow in another
    ls = mean_angular_error(ps.least_squares(imgs, L).normals, n)
    rb = mean_angular_error(ps.robust(imgs, L, discard_dark=0.1, discard_bright=0.1).normals, n)
    assert ls > 2.0 and rb < 0.05


def test_colour_albedo_per_channel():
    n, m = plane_normals((4, 5), (0.0, 0.0, -1.0))
    L = _lights(6, seed=1)
    rgb = np.array([0.2, 0.5, 0.8])
    imgs = lambertian_images(n, L)[..., None] * rgb
    res = ps.least_squares(imgs, L)
    assert res.albedo.shape == (4, 5, 3)
    assert np.allclose(res.albedo, rgb, atol=1e-6)


def test_chrome_sphere_calibration_recovers_lights():
    L = _lights(6, seed=5)
    shape = (201, 201)
    _, mask = sphere_normals(shape, radius=90)
    images = [chrome_sphere_image(shape, l, radius=90)[0] for l in L]
    est = calibrate_lights(images, mask)
    ang = np.degrees(np.arccos(np.clip((est * L).sum(1), -1, 1)))
    assert ang.max() < 1.0


def test_normals_png_colours():
    rgb = normals_to_rgb(np.array([[[0.0, 0.0, -1.0], [np.nan] * 3]]))
    assert rgb[0, 0].tolist() == [128, 128, 255] and rgb[0, 1].tolist() == [0, 0, 0]


@pytest.mark.parametrize("lights, message", [
    (np.eye(3)[:2], "at least 3 lights"),
    (np.eye(3) * 2, "not 1"),
    (np.array([[1.0, 0, 0], [0, 1, 0], [np.sqrt(.5), np.sqrt(.5), 0]]), "coplanar"),
])
def test_bad_lights(lights, message):
    with pytest.raises(InvalidInputError, match=message):
        check_lights(lights)


def test_count_mismatch_and_mask_shape():
    L = _lights(4)
    with pytest.raises(InvalidInputError, match="4 light directions"):
        ps.least_squares(np.zeros((5, 4, 4)), L)
    with pytest.raises(InvalidInputError, match="mask"):
        ps.least_squares(np.zeros((4, 4, 4)), L, np.ones((3, 3), bool))
    with pytest.raises(InvalidInputError, match="leaves"):
        ps.robust(np.zeros((4, 4, 4)), L, discard_dark=0.5, discard_bright=0.3)


@pytest.mark.realdata
@pytest.mark.slow
def test_diligent_ball_targets(data_root):
    from stereodepth.active.diligent import read_diligent
    folder = data_root / "photometric" / "diligent_ball"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    s = read_diligent(folder)
    ls = mean_angular_error(ps.least_squares(s.images, s.lights, s.mask).normals, s.normals_gt)
    rb = mean_angular_error(ps.robust(s.images, s.lights, s.mask).normals, s.normals_gt)
    assert abs(ls - 4.3) <= 0.3
    assert rb <= 2.0
