"""``stereodepth mvs``: outputs on a small ray-cast JSON scene, and one-line errors with nothing written."""

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from stereodepth.cli.app import app
from stereodepth.io.pfm import read_pfm
from stereodepth.io.ply import read_ply


def test_mvs_planesweep_writes_everything(scene_dir, tmp_path):
    folder, r = scene_dir
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["mvs", str(folder), "-o", str(out), "--method", "planesweep", "--views", "3",
                                   "--scale", "0.5"])
    assert res.exit_code == 0, res.output
    depth = read_pfm(out / "depth" / "view01.pfm")
    assert depth.shape == (30, 40)
    gt = cv2.resize(r.depths[1], (40, 30), interpolation=cv2.INTER_NEAREST)
    assert not np.isinf(depth).any()  # "no depth" is NaN in the file, as stated for OUT/depth
    rel = np.abs(depth - gt) / gt
    assert np.mean(np.where(np.isfinite(rel), rel, 1.0) < 0.03) > 0.7
    assert np.load(out / "normal" / "view01.npy").shape == (30, 40, 3)
    assert (out / "cameras" / "scene.json").is_file()
    pts, cols = read_ply(out / "fused.ply")
    assert len(pts) > 100 and cols is not None
    assert (out / "depth_montage.png").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.partial")]


@pytest.mark.parametrize("args,message", [
    (["--depth-range", "5,2"], "0 < near < far"),
    (["--depth-range", "0,2"], "0 < near < far"),
    (["--method", "magic"], "unknown --method"),
    (["--views", "0"], "--views must be >= 1"),
])
def test_mvs_bad_options(scene_dir, tmp_path, args, message):
    folder, _ = scene_dir
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["mvs", str(folder), "-o", str(out), *args])
    assert res.exit_code == 2 and message in res.output and len(res.output.strip().splitlines()) == 1
    assert not out.exists() and not list(tmp_path.iterdir())


def test_mvs_bad_scenes(tmp_path, scene_dir):
    folder, _ = scene_dir
    one = tmp_path / "one"
    one.mkdir()
    text = (folder / "scene.json").read_text()
    import json
    doc = json.loads(text)
    doc["views"] = doc["views"][:1]
    (one / "scene.json").write_text(json.dumps(doc))
    cv2.imwrite(str(one / "view00.png"), cv2.imread(str(folder / "view00.png")))
    for scene, message in [(one, "at least two views"), (tmp_path / "missing", "does not exist"),
                           (tmp_path, "no scene found")]:
        res = CliRunner().invoke(app, ["mvs", str(scene), "-o", str(tmp_path / "out")])
        assert res.exit_code == 2 and message in res.output, res.output
        assert not (tmp_path / "out").exists()
