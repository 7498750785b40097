"""Image scaling by rule (issue 10, item 4): the working scale [0, 255] follows from the dtype and an explicit
bit_depth / value_range, decided once per pair; unsupported dtypes are refused at the boundary; images.py does not
import the colour-space module back."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import scenes
import stereodepth
from stereodepth import ConfigError, InvalidInputError, Pipeline, match
from stereodepth.images import intensity_scale, prepare_pair, to_float, validate_image

SRC = Path(stereodepth.__file__).parent


def _twelve_bit(image8: np.ndarray) -> np.ndarray:
    """An 8-bit image as 12-bit data (full scale 4095), rounded."""
    return ((image8.astype(np.uint32) * 4095 + 127) // 255).astype(np.uint16)


# --- the rule ---------------------------------------------------------------------------------------------------------

def test_hand_values_of_the_rule():
    u8 = np.array([[0, 1, 128, 255]] * 8 * 2, np.uint8).reshape(8, 8)
    np.testing.assert_array_equal(to_float(u8), u8.astype(np.float32))
    u16 = np.full((8, 8), 65535, np.uint16)
    u16[0, 0], u16[0, 1] = 257, 0
    f = to_float(u16)
    assert f[0, 0] == 1.0 and f[0, 1] == 0.0 and f[1, 1] == 255.0
    twelve = np.full((8, 8), 4095, np.uint16)
    twelve[0, 0] = 0
    twelve[0, 1] = 819  # 819 * 255 / 4095 = 51
    f12 = to_float(twelve, bit_depth=12)
    assert f12[0, 0] == 0.0 and f12[1, 1] == 255.0 and abs(f12[0, 1] - 51.0) < 1e-4
    unit = np.full((8, 8), 0.5, np.float32)
    assert to_float(unit)[0, 0] == 0.5  # floats are on [0, 255] unless told otherwise
    assert to_float(unit, value_range=(0, 1))[0, 0] == 127.5
    assert abs(to_float(unit, value_range=(-1, 1))[0, 0] - 191.25) < 1e-4
    assert intensity_scale(np.uint16) == (0.0, 65535.0)
    assert intensity_scale(np.uint8, bit_depth=6) == (0.0, 63.0)
    assert intensity_scale(np.float64) == (0.0, 255.0)


def test_converted_data_converted_again_is_unchanged():
    rng = np.random.default_rng(0)
    for image in (rng.integers(0, 4096, (9, 11), dtype=np.uint16), rng.random((9, 11, 3)) * 255):
        once = to_float(image, bit_depth=12) if image.dtype == np.uint16 else to_float(image)
        np.testing.assert_array_equal(to_float(once), once)
    dark = np.full((8, 8), 0.8, np.float32)  # a dark float image is not mistaken for a [0, 1] one
    np.testing.assert_array_equal(to_float(dark), dark)


def test_mismatched_max_float_pair_gets_one_scale():
    rng = np.random.default_rng(1)
    left = rng.random((16, 16)).astype(np.float32)
    left[0, 0] = 1.0
    right = left * np.float32(1.01)  # max 1.01: the old rule scaled left by 255 and right by 1
    a, b = prepare_pair(left, right, value_range=(0, 1))
    np.testing.assert_allclose(b, a * 1.01, rtol=1e-5)
    a, b = prepare_pair(left * 255, right * 255)
    np.testing.assert_allclose(b, a * 1.01, rtol=1e-5)


def test_unit_float_pair_without_a_range_warns_and_with_one_matches():
    s = scenes.steps()
    left, right = s.left.astype(np.float32) / 255, s.right.astype(np.float32) / 255
    with pytest.warns(UserWarning, match="value_range=\\(0, 1\\)"):
        prepare_pair(left, right)
    ref = match(s.left, s.right, s.max_disparity)
    got = match(left, right, s.max_disparity, value_range=(0, 1))
    assert np.mean((got == ref) | (np.isnan(got) & np.isnan(ref))) > 0.99


def test_twelve_bit_pair_lands_on_the_eight_bit_scale():
    s = scenes.steps()
    l12, r12 = _twelve_bit(s.left), _twelve_bit(s.right)
    a, b = prepare_pair(l12, r12, bit_depth=12)
    assert np.abs(a - s.left).max() <= 0.5 * 255 / 4095 + 1e-4  # within the 12-bit quantisation step
    assert np.abs(b - s.right).max() <= 0.5 * 255 / 4095 + 1e-4
    a16, _ = prepare_pair(l12, r12)  # as 16-bit data the same pair is ~16 times too dark
    assert a16.max() < 16.0


# --- refusals ---------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("dtype", [np.int64, np.uint32, np.bool_, np.float16, np.int16, np.int8, np.uint64,
                                   np.complex64])
@pytest.mark.parametrize("preset", ["fast", "default"])
def test_unsupported_dtypes_are_refused_at_the_boundary(dtype, preset):
    image = (np.arange(16 * 20).reshape(16, 20) % 2).astype(dtype)
    with pytest.raises(InvalidInputError, match=f"unsupported dtype {np.dtype(dtype)}"):
        match(image, image, 4, preset=preset)
    with pytest.raises(InvalidInputError, match="unsupported"):
        validate_image(image)
    with pytest.raises(InvalidInputError, match="unsupported"):
        to_float(image)


def test_bad_scale_settings_are_refused():
    u16 = np.full((8, 8), 5000, np.uint16)
    with pytest.raises(InvalidInputError, match="above the 12-bit full scale 4095"):
        prepare_pair(u16, u16, bit_depth=12)
    with pytest.raises(InvalidInputError, match="from 1 to 16"):
        to_float(u16, bit_depth=17)
    with pytest.raises(InvalidInputError, match="from 1 to 8"):
        to_float(u16.astype(np.uint8), bit_depth=12)
    with pytest.raises(InvalidInputError, match="value_range"):
        to_float(u16.astype(np.float32), bit_depth=12)
    with pytest.raises(InvalidInputError, match="not both"):
        to_float(u16, bit_depth=12, value_range=(0, 4095))
    with pytest.raises(InvalidInputError, match="hi > lo"):
        to_float(u16, value_range=(1, 1))
    with pytest.raises(InvalidInputError, match="same dtype"):
        prepare_pair(u16, u16.astype(np.uint8))


# --- configuration and CLI --------------------------------------------------------------------------------------------

def test_scale_settings_round_trip_through_toml_and_are_checked():
    pipe = Pipeline.preset("default")
    pipe.bit_depth = 12
    text = pipe.to_toml()
    assert "bit_depth = 12" in text
    assert Pipeline.from_toml(text).bit_depth == 12
    pipe = Pipeline.preset("default")
    pipe.value_range = (0.0, 1.0)
    assert Pipeline.from_toml(pipe.to_toml()).value_range == (0.0, 1.0)
    with pytest.raises(ConfigError, match="bit_depth"):
        Pipeline.from_toml('[images]\nbit_depth = 20\n')
    s = scenes.steps()
    l12, r12 = _twelve_bit(s.left), _twelve_bit(s.right)
    from_config = Pipeline.from_toml('[images]\nbit_depth = 12\n').run(l12, r12, s.max_disparity)
    from_call = Pipeline().run(l12, r12, s.max_disparity, bit_depth=12)
    assert from_config.tobytes() == from_call.tobytes()


def test_cli_bit_depth(tmp_path):
    from typer.testing import CliRunner

    from stereodepth.cli.app import app
    from stereodepth.io import read_disparity, write_image

    s = scenes.steps()
    l12, r12 = _twelve_bit(s.left), _twelve_bit(s.right)
    write_image(tmp_path / "l.png", l12)
    write_image(tmp_path / "r.png", r12)
    runner = CliRunner()
    out = tmp_path / "d.pfm"
    res = runner.invoke(app, ["match", str(tmp_path / "l.png"), str(tmp_path / "r.png"), "-o", str(out),
                              "-D", str(s.max_disparity), "--bit-depth", "12"])
    assert res.exit_code == 0, res.output
    expected = match(l12, r12, s.max_disparity, bit_depth=12)
    np.testing.assert_array_equal(read_disparity(out), expected)
    bad = tmp_path / "bad.pfm"
    res = runner.invoke(app, ["match", str(tmp_path / "l.png"), str(tmp_path / "r.png"), "-o", str(bad),
                              "-D", str(s.max_disparity), "--bit-depth", "8"])
    assert res.exit_code == 2 and "full scale" in res.output and not bad.exists()


# --- the house --------------------------------------------------------------------------------------------------------

def test_images_does_not_import_the_colour_space_module_and_names_are_defined_once():
    tree = ast.parse((SRC / "images.py").read_text())
    imported = [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert not [m for m in imported if "cost" in m or "colour" in m], imported
    assert not hasattr(stereodepth.images, "COLOUR_SPACES")
    from stereodepth.cost.colour_space import COLOUR_SPACES
    assert set(COLOUR_SPACES) == {"gray", "rgb", "luv", "lab", "ycbcr"}


# --- real data: the 12-bit case of the issue --------------------------------------------------------------------------

@pytest.mark.realdata
def test_adirondack_x16_as_twelve_bit(data_root):
    from stereodepth.datasets.middlebury2014 import load_scene
    from stereodepth.metrics import middlebury_metrics

    folder = data_root / "middlebury2014_trainingQ" / "Adirondack"
    if not folder.is_dir():
        pytest.skip(f"MiddEval3-Q scene not found at {folder}")
    sc = load_scene(folder)
    l16, r16 = sc.left.astype(np.uint16) * 16, sc.right.astype(np.uint16) * 16
    d8 = match(sc.left, sc.right, sc.max_disparity, dense=True)
    d12 = match(l16, r16, sc.max_disparity, dense=True, bit_depth=12)

    def bad2(d):
        return middlebury_metrics(d, sc.gt, mask=sc.metadata["mask"], region="all",
                                  max_disparity=sc.metadata["ndisp"])["bad2"]

    # measured: 8-bit 4.36 %, x16 as 16-bit 4.97 %, x16 with bit_depth=12 4.36 %; 99.6 % of pixels identical
    assert abs(bad2(d12) - bad2(d8)) < 0.05
    assert np.mean(d12 == d8) > 0.99


def test_point_colours_follow_the_stated_bit_depth():
    from types import SimpleNamespace

    from stereodepth.depth import disparity_to_points

    calib = SimpleNamespace(focal=100.0, baseline=1.0, doffs=0.0, cam0=np.array([[100.0, 0, 4], [0, 100.0, 4],
                                                                                   [0, 0, 1]]))
    disp = np.full((8, 8), 10.0, np.float32)
    image = np.full((8, 8), 4095, np.uint16)
    _, colours = disparity_to_points(disp, calib, image=image, bit_depth=12)
    assert (colours == 255).all()
    _, dark = disparity_to_points(disp, calib, image=image)  # read as 16-bit: 4095 / 257 = 15.9
    assert (dark == 16).all()


def test_unit_gray_rounds_once_from_float64():
    # (1 + 2 + 4) / 3 / 255 = 7/765: the float64 value rounded once to float32; the 8-bit mean in float32 then
    # divided by 255 in float32 rounds twice and lands on another float32 for some pixels of a random image
    from stereodepth.images import to_gray

    px = np.array([[[1, 2, 4]]], np.uint8).repeat(8, axis=0).repeat(8, axis=1)
    assert to_gray(px, weights="mean", unit=True)[0, 0] == np.float32(7 / 765)
    assert to_gray(px, unit=True)[0, 0] == np.float32((0.299 * 1 + 0.587 * 2 + 0.114 * 4) / 255)
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (64, 64, 3)).astype(np.uint8)
    once = to_gray(img, weights="mean", unit=True)
    assert np.array_equal(once, (img.astype(np.float64) / 255).mean(axis=2).astype(np.float32))
    assert (once != to_gray(img, weights="mean") / np.float32(255)).any()
    wide = rng.integers(0, 65536, (8, 8, 4)).astype(np.uint16)  # alpha dropped, full 16-bit scale
    assert np.array_equal(to_gray(wide, weights="mean", unit=True),
                          (wide[:, :, :3] / 65535.0).mean(axis=2).astype(np.float32))
    with pytest.raises(InvalidInputError):
        to_gray(np.zeros((4, 4), np.int32), unit=True)
