"""The HTML report in headless Chromium: it loads, every scene's row and image is there, no console message."""

import re
import shutil
import subprocess

import numpy as np
import pytest

from bench_fixtures import kitti_split, legacy_scene, middlebury2014_scene
from stereodepth.bench import resolve_all, run, write_report

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium not installed (Debian: apt-get install -y chromium); "
                                             "the HTML report test needs it")
def test_report_in_headless_chromium(tmp_path):
    root = tmp_path / "data"
    middlebury2014_scene(root / "Art", seed=0)
    legacy_scene(root / "tsukuba", scale=16)
    kitti_split(root / "kitti", 2012, frames=("000000",))
    out = tmp_path / "out"
    result = run([root], resolve_all("opencv-sgbm,opencv-bm"), out)
    index = write_report(result, out)
    proc = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--use-angle=swiftshader",
                           "--enable-unsafe-swiftshader", "--enable-logging=stderr", "--v=0", "--virtual-time-budget=10000", f"--user-data-dir={tmp_path / 'profile'}",
                           "--dump-dom", index.as_uri()], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    assert "<h1>stereodepth bench report</h1>" in dom
    keys = sorted({r["key"] for r in result.records})
    assert keys == ["kitti2012/000000", "middlebury2001/tsukuba", "middlebury2014/Art"]
    for key in keys:
        assert len(re.findall(f'<tr class="scene-row" data-scene="{re.escape(key)}"', dom)) == 2  # one per method
        assert '<div class="scene" id="scene-' in dom and f'data-scene="{key}"' in dom
    images = re.findall(r"<img [^>]*>", dom)
    plots = len(list((out / "plots").glob("*.svg")))
    # left, GT, and per method its map, its errors and its paper figure
    assert len(images) == plots + len(keys) * (2 + 2 * 3)
    broken = [i for i in images if re.search(r'class="[^"]*\bbroken\b', i)]
    assert not broken, broken  # every image loaded (onerror marks the broken ones)
    console = [line for line in proc.stderr.splitlines() if "CONSOLE" in line]
    assert not console, console
    # the 3D viewer of each calibrated scene's cloud (the first method's), embedded; tsukuba has no calibration
    frames = re.findall(r'<iframe class="viewer" src="([^"]+)"', dom)
    assert sorted(frames) == sorted(r["files"]["view"] for r in result.records if r["method"] == "opencv-sgbm"
                                    and r["key"] != "middlebury2001/tsukuba")
    assert len(frames) == 2


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium not installed; the viewer test needs it")
def test_report_viewer_pages_load_and_draw_the_cloud(tmp_path):
    from test_viewer import page_payload
    from test_viewer_chromium import chromium

    from stereodepth.bench.pictures import VIEW_BUDGET
    from stereodepth.depth import disparity_to_points
    from stereodepth.io import read_pfm

    root = tmp_path / "data"
    middlebury2014_scene(root / "Art", seed=0)
    out = tmp_path / "out"
    result = run([root], resolve_all("opencv-sgbm"), out)
    write_report(result, out)
    record = result.records[0]
    page = out / record["files"]["view"]
    item = page_payload(page.read_text())["items"][0]
    disp = read_pfm(out / record["files"]["disparity"])
    disp[~np.isfinite(disp)] = np.nan
    points, _ = disparity_to_points(disp, result.scenes[0].load().calib)
    assert item["kind"] == "cloud" and item["total"] == len(points) and item["points"]["shape"][0] == min(len(points),
                                                                                                   VIEW_BUDGET)
    report, console = chromium(tmp_path, page)
    assert not console, console
    assert report["items"][0]["drawn"] == item["points"]["shape"][0] > 1000
