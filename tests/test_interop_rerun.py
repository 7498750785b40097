"""``--rerun`` on match, mvs, batch and video: the .rrd is read back with Rerun's own reader (rerun.chunk.RrdReader)
and every entity holds the values the command wrote, with the cameras in Rerun's conventions (parent-from-child
pose: rotation Rᵀ, translation the centre C = -Rᵀ t; Pinhole K; RDF)."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from typer.testing import CliRunner

import scenes
from stereodepth.cli.app import app
from stereodepth.io import MiddleburyCalib, read_disparity, read_ply, write_calib, write_image

rr = pytest.importorskip("rerun", reason="the rerun extra (rerun-sdk) is not installed")

from stereodepth.interop.rerun import (DEFAULT_URL, colors_of, image_of, mat3, read_rrd,  # noqa: E402
                                       rerun_log, resolve_url)

FOCAL, CX, CY, BASELINE, DOFFS = 80.0, 47.5, 23.5, 120.0, 2.0


def _run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _one_line_error(res, text):
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and text in lines[0] and "Traceback" not in res.output, res.output


def _world_of_pixels(fields_pose, fields_pinhole, depth):
    """World points of a depth map as Rerun computes them: X = M (z K⁻¹ [u, v, 1]) + T (parent from child)."""
    M = mat3(fields_pose["Transform3D:mat3x3"][-1][0])
    T = np.asarray(fields_pose["Transform3D:translation"][-1][0])
    K = mat3(fields_pinhole["Pinhole:image_from_camera"][-1][0])
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K).T
    return (rays * depth[..., None]) @ M.T + T


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    base = tmp_path_factory.mktemp("pair")
    scene = scenes.steps(colour=True)
    write_image(base / "left.png", scene.left)
    write_image(base / "right.png", scene.right)
    cam0 = np.array([[FOCAL, 0, CX], [0, FOCAL, CY], [0, 0, 1]])
    cam1 = cam0.copy()
    cam1[0, 2] += DOFFS
    write_calib(base / "calib.txt", MiddleburyCalib(cam0=cam0, cam1=cam1, doffs=DOFFS, baseline=BASELINE, width=96,
                                                    height=48, ndisp=21))
    return base, scene


def test_match_logs_the_pair_maps_cloud_cameras_and_timing(pair, tmp_path):
    base, scene = pair
    out = tmp_path
    res = _run("match", base / "left.png", base / "right.png", "-o", out / "d.pfm", "--calib", base / "calib.txt",
               "--depth", out / "z.pfm", "--cloud", out / "c.ply", "--rerun", out / "m.rrd", "--preset", "fast")
    assert res.exit_code == 0, res.output
    log = read_rrd(out / "m.rrd")
    assert log["world"]["ViewCoordinates:xyz"][0][0] == list(rr.ViewCoordinates.RDF.as_arrow_array()
                                                              .to_pylist()[0])
    left = log["world/cameras/left/image"]
    np.testing.assert_array_equal(image_of(left), scene.left)
    np.testing.assert_allclose(mat3(left["Pinhole:image_from_camera"][0][0]),
                               [[FOCAL, 0, CX], [0, FOCAL, CY], [0, 0, 1]])
    assert left["Pinhole:resolution"][0][0] == [96.0, 48.0]
    right = log["world/cameras/right"]
    np.testing.assert_allclose(right["Transform3D:translation"][0][0], [BASELINE, 0, 0])  # the centre, not t
    np.testing.assert_allclose(mat3(log["world/cameras/right/image"]["Pinhole:image_from_camera"][0][0])[0, 2],
                               CX + DOFFS)
    np.testing.assert_array_equal(image_of(log["world/cameras/right/image"]), scene.right)
    disp = read_disparity(out / "d.pfm")
    np.testing.assert_array_equal(image_of(log["world/cameras/left/image/disparity"]), disp)
    z = read_disparity(out / "z.pfm")
    np.testing.assert_allclose(image_of(log["world/cameras/left/image/depth"], "DepthImage"),
                               np.where(np.isfinite(z), z, 0), rtol=1e-6)
    assert log["world/cameras/left/image/depth"]["DepthImage:meter"][0] == [1.0]
    points, colours = read_ply(out / "c.ply")
    np.testing.assert_allclose(log["world/points"]["Points3D:positions"][0], points, rtol=1e-6)
    np.testing.assert_array_equal(colors_of(log["world/points"]["Points3D:colors"][0]), colours)
    # the logged depth, back-projected the way Rerun does, lands on the cloud the command wrote
    world = _world_of_pixels(log["world/cameras/left"], left, np.where(np.isfinite(z), z, np.nan))
    np.testing.assert_allclose(world[np.isfinite(z)], points, rtol=1e-4, atol=1e-3)
    assert log["timings/match"]["Scalars:scalars"][0][0] > 0


def test_mvs_logs_every_camera_pose_in_rerun_conventions(scene_dir, tmp_path):
    """With the identity or the inverted pose (R, t as they are) the centres and the back-projection fail."""
    from stereodepth.mvs import read_scene

    folder, rendering = scene_dir
    out = tmp_path / "out"
    res = _run("mvs", folder, "-o", out, "--method", "planesweep", "--views", "3", "--rerun", tmp_path / "s.rrd")
    assert res.exit_code == 0, res.output
    log = read_rrd(tmp_path / "s.rrd")
    scene = read_scene(folder)
    assert len(scene.views) == 4
    for i, view in enumerate(scene.views):
        pose = log[f"world/cameras/{view.stem}"]
        assert pose["Transform3D:relation"][0] == [rr.TransformRelation.ParentFromChild.value]
        np.testing.assert_allclose(pose["Transform3D:translation"][0][0], view.center, atol=1e-5)  # float32
        np.testing.assert_allclose(mat3(pose["Transform3D:mat3x3"][0][0]), view.R.T, atol=1e-6)
        image = log[f"world/cameras/{view.stem}/image"]
        np.testing.assert_allclose(mat3(image["Pinhole:image_from_camera"][0][0]), view.K)
        np.testing.assert_array_equal(image_of(image), view.image())
        depth = image_of(log[f"world/cameras/{view.stem}/image/depth"], "DepthImage").astype(np.float64)
        from stereodepth.io.pfm import read_pfm

        np.testing.assert_allclose(depth, np.nan_to_num(read_pfm(out / "depth" / f"{view.stem}.pfm")), rtol=1e-6)
        # the exact ray-cast depth, placed in the world by Rerun's reading of the pose, is the scene's geometry
        gt = rendering.depths[i]
        np.testing.assert_allclose(_world_of_pixels(pose, image, gt), view.backproject(gt), atol=1e-4)
    assert not np.allclose(scene.views[1].center, 0) and not np.allclose(scene.views[1].R, np.eye(3))
    fused, _ = read_ply(out / "fused.ply")
    assert len(log["world/points"]["Points3D:positions"][0]) == len(fused)
    assert {"timings/depth", "timings/fusion"} <= set(log)
    assert sorted(p.name for p in (out / "figures").iterdir()) == [f"{v.stem}.png" for v in scene.views]


def test_batch_logs_one_pair_step_each(pair, tmp_path):
    base, _ = pair
    csv = tmp_path / "pairs.csv"
    csv.write_text(f"left,right,calib\n{base / 'left.png'},{base / 'right.png'},{base / 'calib.txt'}\n"
                   f"{base / 'right.png'},{base / 'left.png'},{base / 'calib.txt'}\n")
    out = tmp_path / "out"
    res = _run("batch", csv, "-o", out, "-D", "20", "--preset", "fast", "--workers", "0", "--depth",
               "--rerun", tmp_path / "b.rrd")
    assert res.exit_code == 0, res.output
    log = read_rrd(tmp_path / "b.rrd")
    disp = log["world/cameras/left/image/disparity"]
    assert len(disp["Image:buffer"]) == 2 and len(log["timings/pair"]["Scalars:scalars"]) == 2
    names = sorted(p.stem for p in out.glob("*.pfm") if not p.stem.endswith("_depth"))
    for row, name in enumerate(names):
        found = [image_of(disp, row=r) for r in range(2)]
        assert any(np.array_equal(f, read_disparity(out / f"{name}.pfm"), equal_nan=True) for f in found)
    assert len(log["world/cameras/left/image/depth"]["DepthImage:buffer"]) == 2


def test_video_logs_every_frame_on_the_frame_timeline(tmp_path):
    from test_video import _frames, _write

    pairs = list(_frames())
    left = _write(tmp_path / "l.avi", [a for a, _ in pairs])
    right = _write(tmp_path / "r.avi", [b for _, b in pairs])
    res = _run("video", left, right, "-o", tmp_path / "out", "-D", "15", "--pfm", "--rerun", tmp_path / "v.rrd")
    assert res.exit_code == 0, res.output
    log = read_rrd(tmp_path / "v.rrd")
    disp = log["world/cameras/left/image/disparity"]
    assert len(disp["Image:buffer"]) == len(pairs)
    for i in range(len(pairs)):
        np.testing.assert_array_equal(image_of(disp, row=i),
                                      read_disparity(tmp_path / "out" / "frames" / f"{i:06d}.pfm"))
        np.testing.assert_array_equal(image_of(log["world/cameras/left/image"], row=i), pairs[i][0][:, :, ::-1])
    assert log["timings/fps"]["Scalars:scalars"][0][0] > 0


def test_missing_extra_is_one_line_before_any_work(pair, tmp_path, monkeypatch):
    base, _ = pair
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun raises ImportError
    res = _run("match", base / "left.png", base / "right.png", "-o", tmp_path / "d.pfm", "-D", "20",
               "--rerun", tmp_path / "m.rrd")
    _one_line_error(res, 'needs the rerun extra')
    assert 'pip install "stereodepth[rerun]"' in res.output and not list(tmp_path.iterdir())


@pytest.mark.parametrize("args,message", [
    (["--rerun", "m.txt"], "unsupported extension"),
    (["--rerun", "m.rrd", "--rerun-connect"], "not both"),
    (["--rerun-url", "http://x"], "takes a Rerun address"),
    (["--rerun", "m.rrd", "--rerun-url", "rerun+http://127.0.0.1:9876/proxy"], "not both"),
    (["--rerun", "nowhere/m.rrd"], "does not exist"),
])
def test_bad_rerun_options_are_refused_before_any_work(pair, tmp_path, monkeypatch, args, message):
    base, _ = pair
    monkeypatch.chdir(tmp_path)
    res = _run("match", base / "left.png", base / "right.png", "-o", tmp_path / "d.pfm", "-D", "20", *args)
    _one_line_error(res, message)
    assert not list(tmp_path.iterdir())


def test_rerun_connect_alone_streams_to_the_local_viewer(pair, tmp_path, monkeypatch):
    import stereodepth.interop.rerun as module

    seen = []
    real = module.rerun_log

    def capture(path, url, name="stereodepth"):
        seen.append(url)
        return real(tmp_path / "captured.rrd", None, name)  # no viewer in the tests: the same log into a file

    monkeypatch.setattr(module, "rerun_log", capture)
    base, _ = pair
    res = _run("match", base / "left.png", base / "right.png", "-o", tmp_path / "d.pfm", "-D", "20",
               "--preset", "fast", "--rerun-connect")
    assert res.exit_code == 0, res.output
    assert seen == [DEFAULT_URL] and resolve_url("rerun+http://10.0.0.2:9876/proxy").endswith("/proxy")
    assert "world/cameras/left/image/disparity" in read_rrd(tmp_path / "captured.rrd")


def test_a_failing_block_leaves_no_recording(tmp_path):
    with pytest.raises(RuntimeError):
        with rerun_log(tmp_path / "x.rrd") as log:
            log.timing("a", 1.0)
            raise RuntimeError("boom")
    assert not list(tmp_path.iterdir())


def test_nothing_imports_rerun_at_load_time():
    import subprocess

    code = ("import sys, stereodepth, stereodepth.cli.app, stereodepth.interop, stereodepth.interop.rerun; "
            "import stereodepth.cli.match, stereodepth.cli.mvs, stereodepth.cli.batch, stereodepth.cli.video; "
            "print('rerun' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stderr
