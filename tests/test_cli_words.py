"""The CLI speaks in flags: errors raised in the Python API's words (``max_disparity``, ``memory_budget=``,
``sbs=True``, ``trusted=True``) reach the command line in the command's own (stereodepth.cli.words)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from stereodepth.cli.app import app
from stereodepth.cli.match import match_command
from stereodepth.cli.words import flag_names, in_flags
from test_cli_contract import api_words

FLAGS = {"max_disparity": ("--max-disparity", None), "min_disparity": ("--min-disparity", None),
         "memory_budget": ("--memory-budget", None), "tiling": ("--tiling", "--no-tiling"), "sbs": ("--sbs", None),
         "depth": ("--depth", None)}


def test_flag_names_come_from_the_command_signature():
    flags = flag_names(match_command.__wrapped__)
    assert flags["max_disparity"] == ("--max-disparity", None)
    assert flags["tiling"] == ("--tiling", "--no-tiling")
    assert "left" not in flags  # an argument has no flag


@pytest.mark.parametrize("message, expected", [
    ("max_disparity (5) must be greater than min_disparity (5)",
     "--max-disparity (5) must be greater than --min-disparity (5)"),
    ("raise the budget (memory_budget= of match() or Pipeline.run(), --memory-budget on the command line)",
     "raise the budget (--memory-budget on the command line)"),
    ("raise the budget (--memory-budget on the command line, memory_budget= in Python)",
     "raise the budget (--memory-budget on the command line)"),
    ("raise the budget (memory_budget=)", "raise the budget (--memory-budget)"),
    ("one side-by-side video (sbs=True, --sbs)", "one side-by-side video (--sbs)"),
    ("past the budget with tiling=False", "past the budget with --no-tiling"),
    ("the depth is NaN; set depth=True", "the depth is NaN; set --depth"),  # one-word names only as name=
    ("/data/max_disparity/x.png: max_disparity.", "/data/max_disparity/x.png: --max-disparity."),  # paths stay
    ("a float32 image needs value_range=(lo, hi)", "a float32 image is read on the scale 0..255: drop --bit-depth"),
    ("x.pt holds objects (Weights only load failed. This file can\x1b[1m still\x1b[0m be loaded. ); pass "
     "trusted=True only if you trust it", "x.pt holds objects; the command line loads checkpoints of plain tensors "
                                          "only"),
    ("the number of columns changed from 3 to 2 at row 2; use `usecols` to select a subset and avoid this error",
     "the number of columns changed from 3 to 2 at row 2"),
])
def test_api_words_become_flags(message, expected):
    assert in_flags(message, FLAGS) == expected
    assert api_words(expected) == []


def _pair(folder):
    rng = np.random.default_rng(0)
    texture = rng.integers(0, 256, (40, 68), dtype=np.uint8)
    cv2.imwrite(str(folder / "l.png"), texture[:, 4:])
    cv2.imwrite(str(folder / "r.png"), texture[:, :-4])
    return folder / "l.png", folder / "r.png"


def test_a_checkpoint_holding_objects_is_refused_in_the_command_lines_words(tmp_path):
    torch = pytest.importorskip("torch")

    class Payload:
        def __reduce__(self):
            return (print, ("this ran",))

    torch.save({"w": Payload()}, tmp_path / "evil.pt")
    left, right = _pair(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    result = CliRunner().invoke(app, ["match", str(left), str(right), "-o", str(out / "d.pfm"), "-D", "8",
                                      "--method", "mccnn", "--weights", str(tmp_path / "evil.pt")])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "holds objects other than tensors" in lines[0], result.stderr
    assert "\x1b" not in lines[0] and "this ran" not in result.output
    assert api_words(lines[0]) == [] and "plain tensors only" in lines[0]
    assert list(out.iterdir()) == []
