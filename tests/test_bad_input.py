"""Bad input (issue 2, part 12): each case exits with code 2 and one ``error:`` line on stderr naming the problem,
no traceback, and no output file left behind. The same cases through the Python API raise InvalidInputError.

A CLI subprocess spends ~1.3 s of CPU on imports alone, so the cases run in one batch subprocess that imports
the typer app once and invokes it per case with its own argv, stdout and stderr (test_cli.run_cli_batch). A few
cases also run as their own ``python -m stereodepth`` processes, which must agree with the batch. Each case writes
into its own empty folder, which must still be empty afterwards.
"""

from __future__ import annotations

import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import pytest

import scenes
from stereodepth import InvalidInputError, StereoDepthError, match
from stereodepth.io import MiddleburyCalib, format_calib, write_calib, write_disparity, write_image
from test_cli import run_cli, run_cli_batch  # the CLI runners shared by the subprocess tests


def _calib(ndisp: int | None = 21) -> MiddleburyCalib:
    cam = np.array([[500.0, 0, 47.5], [0, 500.0, 23.5], [0, 0, 1]])
    return MiddleburyCalib(cam0=cam, cam1=cam, doffs=0.0, baseline=100.0, ndisp=ndisp)


def _inputs(folder: Path) -> Path:
    scene = scenes.steps()  # 96 x 48
    write_image(folder / "left.png", scene.left)
    write_image(folder / "right.png", scene.right)
    write_image(folder / "right_narrow.png", scene.right[:, :80])
    write_image(folder / "right_rgb.png", np.dstack([scene.right] * 3))
    write_image(folder / "tiny.png", scene.left[:3, :3])
    (folder / "empty.png").write_bytes(b"")
    (folder / "corrupt.png").write_bytes(np.random.default_rng(0).integers(0, 256, 600, np.uint8).tobytes())
    png = (folder / "left.png").read_bytes()
    (folder / "truncated.png").write_bytes(png[: len(png) // 2])
    with_nan = scene.left.astype(np.float32)
    with_nan[20, 30] = np.nan
    assert cv2.imwrite(str(folder / "nan.tiff"), with_nan)  # write_image holds 8/16-bit only: OpenCV writes float
    assert cv2.imwrite(str(folder / "float_right.tiff"), scene.right.astype(np.float32))
    write_calib(folder / "calib.txt", _calib())
    write_calib(folder / "calib_no_ndisp.txt", _calib(None))
    (folder / "calib_bad.txt").write_text(format_calib(_calib()) + "ndisp 64\n")  # a line without '='
    write_disparity(folder / "gt.pfm", scene.disparity)
    write_disparity(folder / "gt_small.pfm", scene.disparity[:40, :80])
    write_image(folder / "mask_small.png", np.full((40, 80), 255, np.uint8))
    good_pfm = (folder / "gt.pfm").read_bytes()
    (folder / "truncated.pfm").write_bytes(good_pfm[: len(good_pfm) - 1000])
    (folder / "bad_magic.pfm").write_bytes(b"P7" + good_pfm[2:])
    (folder / "unknown_key.toml").write_text('[cost]\nmethod = "census"\nwindow = [9, 7]\nbogus_knob = 3\n')
    (folder / "unknown_section.toml").write_text('[stereo]\nmethod = "census"\n')
    (folder / "not_toml.toml").write_text("[cost\nmethod = census\n")
    return folder


# name -> (arguments with {i} for the inputs folder and {o} for the case's output folder, words the message names)
CASES: dict[str, tuple[list[str], list[str]]] = {
    "different_sizes": (["match", "{i}/left.png", "{i}/right_narrow.png", "-o", "{o}/d.pfm", "-D", "20"],
                        ["differ in size", "96x48", "80x48"]),
    "gray_vs_rgb": (["match", "{i}/left.png", "{i}/right_rgb.png", "-o", "{o}/d.pfm", "-D", "20"], ["channel"]),
    "missing_image": (["match", "{i}/nope.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20"],
                      ["nope.png", "does not exist"]),
    "corrupt_image": (["match", "{i}/left.png", "{i}/corrupt.png", "-o", "{o}/d.pfm", "-D", "20"],
                      ["corrupt.png", "corrupt"]),
    "truncated_image": (["match", "{i}/truncated.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20"],
                        ["truncated.png"]),
    "empty_image": (["match", "{i}/empty.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20"],
                    ["empty.png", "empty"]),
    "tiny_image": (["match", "{i}/tiny.png", "{i}/tiny.png", "-o", "{o}/d.pfm", "-D", "1"], ["3x3", "at least"]),
    "nan_in_float_image": (["match", "{i}/nan.tiff", "{i}/float_right.tiff", "-o", "{o}/d.pfm", "-D", "20"],
                           ["NaN"]),
    "max_not_above_min": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "5",
                           "--min-disparity", "5"], ["--max-disparity (5)", "--min-disparity (5)"]),
    "range_wider_than_image": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "200"],
                               ["wider than the image", "96 px"]),
    "unknown_preset": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20",
                        "--preset", "fastest"], ["unknown preset", "fastest"]),
    "unknown_cost": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20", "--cost", "sift"],
                     ["unknown cost method", "sift"]),
    "unknown_aggregation": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20",
                             "--aggregation", "bilateral"], ["unknown aggregation method", "bilateral"]),
    "unknown_config_key": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20",
                            "--config", "{i}/unknown_key.toml"], ["bogus_knob"]),
    "unknown_config_section": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20",
                                "--config", "{i}/unknown_section.toml"], ["unknown pipeline section", "stereo"]),
    "config_not_toml": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20",
                         "--config", "{i}/not_toml.toml"], ["not_toml.toml", "TOML"]),
    "missing_config": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20",
                        "--config", "{i}/nope.toml"], ["nope.toml"]),
    "output_extension": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.jpg", "-D", "20"],
                         ["d.jpg", "unsupported", ".pfm"]),
    "depth_extension": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20",
                         "--calib", "{i}/calib.txt", "--depth", "{o}/z.png"], ["--depth", "z.png"]),
    "depth_without_calib": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20",
                             "--depth", "{o}/z.pfm"], ["--calib"]),
    "cloud_without_calib": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20",
                             "--cloud", "{o}/c.ply"], ["--calib"]),
    "no_disparity_range": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm"],
                           ["--max-disparity", "--calib"]),
    "calib_without_ndisp": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm",
                             "--calib", "{i}/calib_no_ndisp.txt"], ["ndisp"]),
    "malformed_calib": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm",
                         "--calib", "{i}/calib_bad.txt"], ["calib_bad.txt", "key=value", "ndisp 64"]),
    "missing_calib": (["match", "{i}/left.png", "{i}/right.png", "-o", "{o}/d.pfm", "-D", "20",
                       "--calib", "{i}/nope.txt"], ["nope.txt", "does not exist"]),
    "eval_truncated_pfm": (["eval", "{i}/truncated.pfm", "{i}/gt.pfm"], ["truncated.pfm", "truncated"]),
    "eval_bad_magic": (["eval", "{i}/gt.pfm", "{i}/bad_magic.pfm"], ["bad_magic.pfm", "not a PFM file"]),
    "eval_sizes_differ": (["eval", "{i}/gt.pfm", "{i}/gt_small.pfm"], ["96x48", "80x40"]),
    "eval_mask_size": (["eval", "{i}/gt.pfm", "{i}/gt.pfm", "--mask", "{i}/mask_small.png"],
                       ["mask", "80x40", "96x48"]),
    "eval_extension": (["eval", "{i}/calib.txt", "{i}/gt.pfm"], ["calib.txt", "extension"]),
}


#: Cases that also run as their own process, one per kind of failure, to check the batch against the real thing.
SEPARATE = ("corrupt_image", "range_wider_than_image", "unknown_config_key", "eval_bad_magic")


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("bad")
    (base / "inputs").mkdir()
    inputs = _inputs(base / "inputs")
    folders, jobs = {}, {}
    for name, (args, _) in CASES.items():
        folders[name] = base / name
        folders[name].mkdir()
        jobs[name] = [a.format(i=inputs, o=folders[name]) for a in args]
    with ThreadPoolExecutor(len(SEPARATE) + 1) as pool:
        batch = pool.submit(run_cli_batch, jobs)
        separate = {name: pool.submit(run_cli, *jobs[name]) for name in SEPARATE}
        return {"batch": {name: (r, folders[name]) for name, r in batch.result().items()},
                "separate": {name: (f.result(), folders[name]) for name, f in separate.items()}}


def check_clean_failure(result: subprocess.CompletedProcess, out: Path, words: list[str]) -> None:
    everything = result.stdout + result.stderr
    assert "Traceback" not in everything, everything
    assert result.returncode == 2, f"exit {result.returncode}\n{everything}"
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got:\n{result.stderr}"
    assert lines[0].startswith("error: "), lines[0]
    for word in words:
        assert word.lower() in lines[0].lower(), f"{word!r} not in {lines[0]!r}"
    assert list(out.iterdir()) == [], f"left behind: {sorted(p.name for p in out.iterdir())}"


@pytest.mark.parametrize("name", sorted(CASES))
def test_cli_bad_input(bad_runs, name):
    result, out = bad_runs["batch"][name]
    check_clean_failure(result, out, CASES[name][1])


@pytest.mark.parametrize("name", SEPARATE)
def test_cli_bad_input_in_its_own_process(bad_runs, name):
    result, out = bad_runs["separate"][name]
    check_clean_failure(result, out, CASES[name][1])
    batch = bad_runs["batch"][name][0]
    assert (result.returncode, result.stderr) == (batch.returncode, batch.stderr)


def test_cli_failure_after_matching_leaves_no_output(tmp_path):
    scene = scenes.steps()
    write_image(tmp_path / "left.png", scene.left)
    write_image(tmp_path / "right.png", scene.right)
    out = tmp_path / "out"
    out.mkdir()
    result = run_cli("match", tmp_path / "left.png", tmp_path / "right.png", "-o", out / "d.pfm", "-D", "20",
                     "--viz", tmp_path / "no_such_folder" / "v.png")
    check_clean_failure(result, out, ["no_such_folder"])


# --- the same through the Python API ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def pair():
    scene = scenes.steps()
    return scene.left, scene.right


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_api_non_finite_float_image(pair, dtype, bad):
    left = pair[0].astype(dtype)
    left[10, 20] = bad
    with pytest.raises(InvalidInputError, match="NaN or infinite"):
        match(left, pair[1].astype(dtype), 20)
    with pytest.raises(InvalidInputError, match="right image"):
        match(pair[1].astype(dtype), left, 20)


@pytest.mark.parametrize("shape,words", [
    ((3, 3), "3x3"),
    ((0, 0), "0x0"),
    ((48, 5), "5x48"),
    ((48,), "shape"),
    ((2, 48, 96, 3), "shape"),
    ((48, 96, 2), "shape"),
])
def test_api_bad_image_shape(shape, words):
    image = np.zeros(shape, np.uint8)
    with pytest.raises(InvalidInputError, match=words):
        match(image, image, 1)


def test_api_bad_image_types(pair):
    left, right = pair
    with pytest.raises(InvalidInputError, match="complex"):
        match(left.astype(np.complex64), right.astype(np.complex64), 20)
    with pytest.raises(InvalidInputError, match="numpy array"):
        match(left.tolist(), right, 20)


def test_api_pair_mismatch(pair):
    left, right = pair
    with pytest.raises(InvalidInputError, match="differ in size: 96x48 vs 80x48"):
        match(left, right[:, :80].copy(), 20)
    with pytest.raises(InvalidInputError, match="channel"):
        match(left, np.dstack([right] * 3), 20)


@pytest.mark.parametrize("max_d,min_d,words", [
    (5, 5, "greater than"),
    (3, 5, "greater than"),
    (200, 0, "wider than the image"),
    (96, 0, "wider than the image"),
    (20.5, 0, "integer"),
    (20, 0.5, "integer"),
    (True, 0, "integer"),
])
def test_api_bad_disparity_range(pair, max_d, min_d, words):
    with pytest.raises(InvalidInputError, match=words):
        match(*pair, max_disparity=max_d, min_disparity=min_d)


def test_api_errors_are_stereodepth_and_value_errors(pair):
    with pytest.raises(StereoDepthError):
        match(*pair, max_disparity=0)
    with pytest.raises(ValueError):  # InvalidInputError is also a ValueError, for callers that catch that
        match(*pair, max_disparity=0)
