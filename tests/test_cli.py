"""The command line end to end, in subprocesses (issue 2, part 11): ``match`` to .pfm/.png/.npy with --calib,
--dense, --depth, --cloud, --viz, --config, stage swaps; ``eval`` (Middlebury with a mask, KITTI); ``demo``; --help.

Each subprocess pays ~1.3 s of CPU for imports (plus Numba cache loading when it matches), so every command runs
once, in a module fixture, and the tests check its outputs. Matching commands run as ``python -m stereodepth``
processes (in parallel after a first call that warms the cache); the quick ones (eval, --help) share one batch
subprocess that imports the typer app once and runs it per command line (see :func:`run_cli_batch`).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import pytest

import scenes
from stereodepth import Pipeline, Stage
from stereodepth.datasets.motorcycle import motorcycle_calib
from stereodepth.io import (MiddleburyCalib, read_disparity, read_image, read_pfm, read_ply, write_calib,
                            write_disparity, write_image)
from stereodepth.io.kitti import encode_kitti_disparity
from stereodepth.viz import colorize_disparity

ROOT = Path(__file__).resolve().parents[1]

FOCAL, CX, CY, DOFFS, BASELINE, NDISP = 500.0, 47.5, 23.5, 2.5, 100.0, 21


def cli_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["COLUMNS"] = "1000"  # keep rich from wrapping help examples, tables and long tmp paths
    env["NO_COLOR"] = "1"
    env.pop("FORCE_COLOR", None)
    return env


def run_cli(*args, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stereodepth", *map(str, args)], capture_output=True, text=True,
                          env=cli_env(), timeout=timeout, cwd=ROOT)


#: Runs the CLI once per command line in one process: JSON {name: argv} on stdin -> {name: [code, stdout, stderr]}.
#: SystemExit gives the exit code; any other exception prints its traceback into that stderr, as the interpreter would.
BATCH_DRIVER = r"""
import contextlib, io, json, sys, traceback
from stereodepth.cli.app import app
results = {}
for name, argv in json.load(sys.stdin).items():
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            app(argv, prog_name="stereodepth")
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:
            traceback.print_exc()
            code = 1
    results[name] = [code, out.getvalue(), err.getvalue()]
json.dump(results, sys.__stdout__)
"""


def run_cli_batch(jobs: dict[str, list]) -> dict[str, subprocess.CompletedProcess]:
    """Run several command lines in one subprocess (one import); each gets its own exit code, stdout and stderr."""
    argvs = {name: [str(a) for a in args] for name, args in jobs.items()}
    proc = subprocess.run([sys.executable, "-c", BATCH_DRIVER], input=json.dumps(argvs), capture_output=True,
                          text=True, env=cli_env(), timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return {name: subprocess.CompletedProcess(argvs[name], code, out, err)
            for name, (code, out, err) in json.loads(proc.stdout).items()}


def run_many(jobs: dict[str, list], workers: int = 4) -> dict[str, subprocess.CompletedProcess]:
    with ThreadPoolExecutor(workers) as pool:
        futures = {name: pool.submit(run_cli, *args) for name, args in jobs.items()}
        return {name: f.result() for name, f in futures.items()}


def table_row(text: str, label: str) -> list[float]:
    """The numbers of the table row whose first cell starts with ``label``."""
    for line in text.splitlines():
        cells = line.strip().split()
        if line.strip().startswith(label):
            return [float(c) for c in cells if re.fullmatch(r"-?\d+(\.\d+)?|inf|nan", c)]
    raise AssertionError(f"no row {label!r} in:\n{text}")


def assert_ok(result: subprocess.CompletedProcess) -> None:
    assert result.returncode == 0, f"exit {result.returncode}\nstdout:\n{result.stdout}\nstderr:\n{result.stderr}"
    assert "Traceback" not in result.stdout + result.stderr


def within_1px(disp: np.ndarray, scene: scenes.Scene) -> float:
    return 100.0 * float((np.abs(disp - scene.disparity) <= 1.0)[scenes.interior(scene)].mean())


# --- inputs -----------------------------------------------------------------------------------------------------------

def _eval_middlebury_inputs(folder: Path) -> dict:
    """GT with a no-GT band, a mask with an occluded band, and an estimate with known errors (hand-counted below)."""
    gt = scenes.steps().disparity.copy()  # 48 x 96, levels 4 / 10 / 16
    gt[0:4, :] = np.nan  # 384 px without GT -> 4224 scored in "all"
    mask = np.full(gt.shape, 255, np.uint8)
    mask[:, 0:12] = 128  # occluded band: 44 rows x 12 = 528 px with GT -> 3696 nonocc
    mask[0:4, :] = 0
    est = np.where(np.isnan(gt), 5.0, gt).astype(np.float32)
    est[4:48, 0:6] += 3.0  # 264 px, occluded, error 3 (bad0.5, bad1, bad2)
    est[4:48, 50:52] += 1.5  # 88 px, nonocc, error 1.5 (bad0.5, bad1)
    est[10:12, 90:96] = np.nan  # 12 px, nonocc, invalid
    write_disparity(folder / "gt.pfm", gt)
    write_disparity(folder / "est.pfm", est)
    write_image(folder / "mask.png", mask)
    return {"est": folder / "est.pfm", "gt": folder / "gt.pfm", "mask": folder / "mask.png"}


def _eval_kitti_inputs(folder: Path) -> dict:
    gt = scenes.steps().disparity.copy()
    gt[0:8, :] = np.nan  # 3840 GT px
    est = np.where(np.isnan(gt), 5.0, gt).astype(np.float32)
    est[8:48, 0:8] += 4.0  # 320 px: error 4 > 3 px and 4 / 4 > 5 % -> outliers
    est[8:48, 60:70] += 2.5  # 400 px: error 2.5 <= 3 px -> not outliers
    write_disparity(folder / "gt_kitti.png", gt)
    write_disparity(folder / "est_kitti.png", est)
    return {"est": folder / "est_kitti.png", "gt": folder / "gt_kitti.png"}


@pytest.fixture(scope="module")
def cli(tmp_path_factory):
    """Write the inputs, run every command once, and hand the tests the results and paths."""
    base = tmp_path_factory.mktemp("cli")
    rgb = scenes.steps(colour=True)
    gray = scenes.steps()
    write_image(base / "rgb_left.png", rgb.left)
    write_image(base / "rgb_right.png", rgb.right)
    write_image(base / "left.png", gray.left)
    write_image(base / "right.png", gray.right)
    cam = np.array([[FOCAL, 0, CX], [0, FOCAL, CY], [0, 0, 1]])
    cam1 = cam.copy()
    cam1[0, 2] += DOFFS
    write_calib(base / "calib.txt", MiddleburyCalib(cam0=cam, cam1=cam1, doffs=DOFFS, baseline=BASELINE, width=96,
                                                    height=48, ndisp=NDISP, vmin=4, vmax=16))
    config = Pipeline.preset("fast")
    config.refinement.median_size = 5
    config.refinement.speckle_size = 20
    (base / "config.toml").write_text(config.to_toml())
    for name in ("full", "kitti", "npy", "demo"):
        (base / name).mkdir()
    mid = _eval_middlebury_inputs(base)
    kit = _eval_kitti_inputs(base)

    full = ["match", base / "rgb_left.png", base / "rgb_right.png", "-o", base / "full" / "disp.pfm",
            "--calib", base / "calib.txt", "--dense", "--depth", base / "full" / "depth.pfm",
            "--cloud", base / "full" / "cloud.ply", "--viz", base / "full" / "viz.png"]
    results = {"full": run_cli(*full)}  # first alone: it loads (or compiles) the Numba cache for the others
    quick = {
        "eval": ["eval", mid["est"], mid["gt"], "--mask", mid["mask"], "--max-disparity", "20"],
        "eval_nomask": ["eval", mid["est"], mid["gt"]],
        "eval_kitti": ["eval", kit["est"], kit["gt"], "--kitti"],
        "help_match": ["match", "--help"],
        "help_eval": ["eval", "--help"],
        "help_demo": ["demo", "--help"],
        "help": ["--help"],
    }
    with ThreadPoolExecutor(4) as pool:
        batch = pool.submit(run_cli_batch, quick)
        results.update(run_many({
            "kitti": ["match", base / "left.png", base / "right.png", "-o", base / "kitti" / "disp.png", "-D", "20",
                      "--config", base / "config.toml"],
            "npy": ["match", base / "left.png", base / "right.png", "-o", base / "npy" / "disp.npy",
                    "--max-disparity", "20", "--min-disparity", "2", "--preset", "fast", "--cost", "ad",
                    "--aggregation", "box"],
            "demo": ["demo", "--out", base / "demo"],
        }, workers=3))
        results.update(batch.result())
    return {"base": base, "rgb": rgb, "gray": gray, "config": config, "results": results}


# --- match ------------------------------------------------------------------------------------------------------------

def test_match_with_calib_dense_depth_cloud_viz(cli):
    result, base, scene = cli["results"]["full"], cli["base"], cli["rgb"]
    assert_ok(result)
    assert "0..20" in result.stdout  # the range came from calib ndisp = 21
    out = base / "full"
    assert sorted(p.name for p in out.iterdir()) == ["cloud.ply", "depth.pfm", "disp.pfm", "viz.png"]
    for name in ("cloud.ply", "depth.pfm", "disp.pfm", "viz.png"):
        assert str(out / name) in result.stdout
    disp = read_disparity(out / "disp.pfm")
    assert disp.shape == (48, 96) and disp.dtype == np.float32
    assert not np.isnan(disp).any()  # --dense
    assert within_1px(disp, scene) >= 95.0


def test_match_depth_is_focal_baseline_over_disparity(cli):
    out = cli["base"] / "full"
    disp = read_disparity(out / "disp.pfm")
    depth = read_pfm(out / "depth.pfm")
    np.testing.assert_allclose(depth, FOCAL * BASELINE / (disp.astype(np.float64) + DOFFS), rtol=1e-5)


def test_match_cloud_matches_depth_and_left_colours(cli):
    out, scene = cli["base"] / "full", cli["rgb"]
    depth = read_pfm(out / "depth.pfm")
    points, colours = read_ply(out / "cloud.ply")
    assert points.shape == (48 * 96, 3)  # dense and every depth finite: one point per pixel, row-major
    ys, xs = np.mgrid[0:48, 0:96]
    z = depth.ravel()
    np.testing.assert_allclose(points[:, 2], z, rtol=1e-5)
    np.testing.assert_allclose(points[:, 0], (xs.ravel() - CX) * z / FOCAL, rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(points[:, 1], (ys.ravel() - CY) * z / FOCAL, rtol=1e-4, atol=1e-3)
    np.testing.assert_array_equal(colours, scene.left.reshape(-1, 3))


def test_match_viz_uses_calib_vmin_vmax(cli):
    """The figure holds the left image and the disparity coloured over calib's vmin..vmax, pixel for pixel."""
    out = cli["base"] / "full"
    viz = read_image(out / "viz.png")
    disp = read_disparity(out / "disp.pfm")
    def found(panel):  # the panel appears in the figure pixel for pixel (float sums: below one grey level)
        return cv2.matchTemplate(viz, panel, cv2.TM_SQDIFF).min() < 0.5

    assert found(colorize_disparity(disp, vmin=4, vmax=16)) and found(cli["rgb"].left)
    assert not found(colorize_disparity(disp, vmin=0, vmax=20))


def test_match_kitti_png_with_toml_config(cli):
    result, base, scene = cli["results"]["kitti"], cli["base"], cli["gray"]
    assert_ok(result)
    written = cv2.imread(str(base / "kitti" / "disp.png"), cv2.IMREAD_UNCHANGED)
    assert written.dtype == np.uint16 and written.shape == (48, 96)
    expected = Pipeline.from_toml(base / "config.toml").run(scene.left, scene.right, 20)
    np.testing.assert_array_equal(written, encode_kitti_disparity(expected))  # the config is what ran
    disp = read_disparity(base / "kitti" / "disp.png")
    assert np.isnan(disp).any()  # not --dense: the left band is invalid (0 in the PNG)
    assert within_1px(np.where(np.isnan(disp), scene.disparity, disp), scene) >= 95.0
    assert np.isfinite(disp[scenes.interior(scene)]).mean() >= 0.95


def test_match_npy_with_swapped_stages_and_min_disparity(cli):
    result, base, scene = cli["results"]["npy"], cli["base"], cli["gray"]
    assert_ok(result)
    assert "2..20" in result.stdout
    disp = np.load(base / "npy" / "disp.npy")
    assert disp.dtype == np.float32 and disp.shape == (48, 96)
    pipe = Pipeline.preset("fast").with_methods(cost="ad", aggregation="box")
    # the swap keeps out_of_view and brings ad's own SGM penalties (in its units), not census's
    assert pipe.cost == Stage("ad", {"out_of_view": 0.75}) and pipe.aggregation == Stage("box")
    assert (pipe.optimizer.params["p1"], pipe.optimizer.params["p2"]) == (20.8, 332.8)
    expected = pipe.run(scene.left, scene.right, 20, 2)
    assert disp.tobytes() == expected.tobytes()
    assert within_1px(disp, scene) >= 90.0


# --- eval -------------------------------------------------------------------------------------------------------------

def test_eval_middlebury_table_with_mask(cli):
    result = cli["results"]["eval"]
    assert_ok(result)
    n_all, n_nonocc = 4224, 3696  # hand-counted in _eval_middlebury_inputs
    assert re.search(r"metric\s+nonocc\s+all", result.stdout)
    assert table_row(result.stdout, "bad2 (%)") == pytest.approx([0.0, round(100 * 264 / n_all, 2)], abs=0.006)
    assert table_row(result.stdout, "bad1 (%)") == pytest.approx(
        [round(100 * 88 / n_nonocc, 2), round(100 * 352 / n_all, 2)], abs=0.006)
    assert table_row(result.stdout, "bad4 (%)") == [0.0, 0.0]
    assert table_row(result.stdout, "invalid (%)") == pytest.approx(
        [round(100 * 12 / n_nonocc, 2), round(100 * 12 / n_all, 2)], abs=0.006)
    assert table_row(result.stdout, "avgerr (px)") == pytest.approx(
        [round(88 * 1.5 / (n_nonocc - 12), 2), round((264 * 3 + 88 * 1.5) / (n_all - 12), 2)], abs=0.006)
    assert table_row(result.stdout, "A50 (px)") == [0.0, 0.0]
    assert table_row(result.stdout, "A95 (px)") == [0.0, 3.0]  # 6.25 % of "all" have error 3
    assert table_row(result.stdout, "A99 (px)") == [1.5, 3.0]  # nonocc: the top 1 % are 12 invalid + 1.5 px ones


def test_eval_middlebury_without_mask_scores_all_gt_pixels(cli):
    result = cli["results"]["eval_nomask"]
    assert_ok(result)
    assert "nonocc" not in result.stdout
    assert table_row(result.stdout, "bad2 (%)") == pytest.approx([round(100 * 264 / 4224, 2)], abs=0.006)


def test_eval_kitti_table(cli):
    result = cli["results"]["eval_kitti"]
    assert_ok(result)
    assert "D1" in result.stdout
    rows = [line for line in result.stdout.splitlines() if re.search(r"\d+\.\d\d", line)]
    assert len(rows) == 1
    d1_all, d1_est, density, epe_all, epe_est = (float(v) for v in rows[0].replace("│", " ").split())
    assert d1_all == d1_est == pytest.approx(100 * 320 / 3840, abs=0.006)
    assert density == 100.0
    assert epe_all == epe_est == pytest.approx((320 * 4 + 400 * 2.5) / 3840, abs=0.006)


# --- demo -------------------------------------------------------------------------------------------------------------

def test_demo_writes_its_files_and_prints_bad2(cli):
    result, out = cli["results"]["demo"], cli["base"] / "demo"
    assert_ok(result)
    assert sorted(p.name for p in out.iterdir()) == ["cloud.ply", "depth.pfm", "disparity.pfm", "disparity.png"]
    for name in ("cloud.ply", "depth.pfm", "disparity.pfm", "disparity.png"):
        assert str(out / name) in result.stdout
    disp = read_disparity(out / "disparity.pfm")
    assert disp.shape == (500, 741) and not np.isnan(disp).any()
    calib = motorcycle_calib()
    depth = read_pfm(out / "depth.pfm")
    np.testing.assert_allclose(depth, calib.focal * calib.baseline / (disp.astype(np.float64) + calib.doffs),
                               rtol=1e-5)
    points, colours = read_ply(out / "cloud.ply")
    assert points.shape == (500 * 741, 3) and colours.shape == (500 * 741, 3)
    assert read_image(out / "disparity.png").shape == (500, 741, 3)
    bad2 = table_row(result.stdout, "bad2 (%)")
    assert len(bad2) == 1 and 0.0 < bad2[0] < 10.5  # measured 7.23 % (default preset, dense, all GT pixels)
    assert re.search(r"in \d+\.\d\d s", result.stdout)


# --- help -------------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("command,example", [
    ("match", "stereodepth match im0.png im1.png -o disp.pfm --max-disparity 128"),
    ("eval", "stereodepth eval disp.pfm disp0GT.pfm --mask mask0nocc.png"),
    ("demo", "stereodepth demo --out"),
])
def test_help_of_each_command_has_an_example(cli, command, example):
    result = cli["results"][f"help_{command}"]
    assert_ok(result)
    assert "Example" in result.stdout
    assert example in result.stdout


def test_top_level_help_lists_the_commands(cli):
    result = cli["results"]["help"]
    assert_ok(result)
    for command in ("match", "eval", "demo"):
        assert re.search(rf"^\W*{command}\s", result.stdout, re.M)


def test_match_with_a_volume_less_optimizer_says_what_it_switched_off(tmp_path):
    scene = scenes.steps()
    write_image(tmp_path / "im0.png", scene.left)
    write_image(tmp_path / "im1.png", scene.right)
    result = run_cli("match", tmp_path / "im0.png", tmp_path / "im1.png", "-o", tmp_path / "d.pfm", "-D", 20,
                     "--optimizer", "dp")
    assert_ok(result)
    assert "note: optimizer dp returns no cost volume" in result.stdout
    disp = read_disparity(tmp_path / "d.pfm")
    assert within_1px(disp, scene) >= 90.0
