"""viz.figure: the paper figure (left | disparity + colour bar | error + colour bar), hand values and layout."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

import scenes
from stereodepth.cli.app import app
from stereodepth.errors import InvalidInputError
from stereodepth.io import write_image, write_pfm
from stereodepth.viz import MISSING_COLOR, colorize_disparity
from stereodepth.viz.figure import (NO_GT_FIGURE_COLOR, _ticks, bad_rate, colour_bar, depth_figure, error_image,
                                    match_figure)


def _inferno(level: int) -> tuple[int, ...]:
    bgr = cv2.applyColorMap(np.array([[level]], np.uint8), cv2.COLORMAP_INFERNO)[0, 0]
    return tuple(int(v) for v in bgr[::-1])


def _found(image, panel) -> bool:
    return cv2.matchTemplate(image, panel, cv2.TM_SQDIFF).min() < 0.5


def test_ticks_are_round_numbers_inside_the_range():
    assert _ticks(0, 8) == [0, 2, 4, 6, 8]
    assert _ticks(7, 65) == [20, 40, 60]  # (65 - 7) / 4 = 14.5 -> steps of 20
    assert _ticks(0.0, 1.0) == [0, 0.5, 1.0]


def test_error_image_hand_values():
    gt = np.array([[1.0, 1.0, 1.0, np.nan]])
    d = np.array([[1.0, 3.0, np.nan, 5.0]])
    img = error_image(d, gt, max_error=4.0)
    assert tuple(img[0, 0]) == _inferno(0)  # no error: the dark end
    assert tuple(img[0, 1]) == _inferno(128)  # 2 of 4 px: the middle (floor(0.5 * 255 + 0.5) = 128)
    assert tuple(img[0, 2]) == MISSING_COLOR and tuple(img[0, 3]) == NO_GT_FIGURE_COLOR
    assert bad_rate(d, gt, 1.0) == pytest.approx(200 / 3)  # 3 GT pixels: one exact, one off by 2, one missing
    with pytest.raises(InvalidInputError):
        error_image(d, gt[:, :3], 4.0)


def test_colour_bar_runs_low_to_high():
    bar = colour_bar(400, 0.0, 10.0, "px")
    row = bar[np.argmax((bar != 255).any(axis=2).any(axis=1))]  # the first drawn row is the strip
    strip = row[(row != 255).any(axis=1)]
    turbo = cv2.cvtColor(cv2.applyColorMap(np.array([[0, 255]], np.uint8), cv2.COLORMAP_TURBO), cv2.COLOR_BGR2RGB)[0]
    assert tuple(strip[0]) == tuple(turbo[0]) and tuple(strip[-1]) == tuple(turbo[1])
    assert (bar[-20:] < 128).any()  # the label is drawn


def test_match_figure_panels_and_the_error_map_only_with_gt():
    s = scenes.steps(colour=True)
    gt = s.disparity.astype(np.float32)
    disp = gt.copy()
    disp[:, :20] = np.nan
    disp[10:20, 40:60] += 3.0
    without = match_figure(s.left, disp, vmin=4, vmax=16)
    with_gt = match_figure(s.left, disp, gt, vmin=4, vmax=16)
    assert with_gt.shape[1] > without.shape[1] + 90  # a third panel
    assert _found(with_gt, s.left) and _found(with_gt, colorize_disparity(disp, vmin=4, vmax=16))
    assert _found(with_gt, error_image(disp, gt, 8.0))
    assert not _found(without, error_image(disp, gt, 8.0))


def test_depth_figure_colours_near_red():
    depth = np.tile(np.linspace(1.0, 5.0, 64), (32, 1))
    fig = depth_figure(np.zeros((32, 64, 3), np.uint8), depth)
    near = colorize_disparity(-depth, vmin=-float(np.percentile(depth, 99)), vmax=-float(np.percentile(depth, 1)))
    assert _found(fig, near) and near[0, 0, 0] > near[0, -1, 0]  # red where near


def test_match_gt_is_checked_before_any_work(tmp_path):
    s = scenes.steps()
    write_image(tmp_path / "l.png", s.left)
    write_image(tmp_path / "r.png", s.right)
    write_pfm(tmp_path / "gt.pfm", np.zeros((10, 10), np.float32))
    args = ["match", str(tmp_path / "l.png"), str(tmp_path / "r.png"), "-o", str(tmp_path / "d.pfm"), "-D", "20"]
    res = CliRunner().invoke(app, args + ["--viz", str(tmp_path / "f.png"), "--gt", str(tmp_path / "gt.pfm")])
    assert res.exit_code == 2 and "--gt" in res.output and "10x10" in res.output
    res = CliRunner().invoke(app, args + ["--gt", str(tmp_path / "gt.pfm")])
    assert res.exit_code == 2 and "add --viz" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gt.pfm", "l.png", "r.png"]
