"""TSDF fusion (the open3d extra) on sequences rendered by the project's ray caster, whose surface is known
exactly, and the `fuse-tsdf` command on the three folder layouts it reads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import tsdf_scenes
from stereodepth.errors import InvalidInputError

pytest.importorskip("open3d", reason="the open3d extra is not installed")

from stereodepth.cli.app import app  # noqa: E402
from stereodepth.interop.frames import Frame, read_sequence  # noqa: E402
from stereodepth.interop.tsdf import default_voxel, fuse_tsdf  # noqa: E402
from stereodepth.io import read_ply_mesh  # noqa: E402


@pytest.fixture(scope="module")
def planes():
    return tsdf_scenes.planes_sequence(n_views=5, size=(96, 72))


def _median_distance(objects, vertices, voxel) -> float:
    return float(np.median(tsdf_scenes.distance_to_objects(objects, vertices)) / voxel)


def test_fused_mesh_lies_on_the_exact_surface(planes):
    objects, r = planes
    frames = tsdf_scenes.frames_of(r)
    voxel = default_voxel(frames)
    mesh = fuse_tsdf(frames, voxel=voxel)
    assert len(mesh.triangles) > 1000
    assert _median_distance(objects, mesh.vertices, voxel) <= 0.5  # the target
    assert mesh.colors is not None and mesh.colors.dtype == np.uint8
    # the mesh covers the wall and the card, not one patch: its extent is the seen surface's
    seen = np.concatenate([np.asarray(f.depth)[np.isfinite(f.depth)] for f in frames])
    assert np.ptp(mesh.vertices @ r.Rs[2][2] + r.ts[2][2]) > 0.5 * np.ptp(seen)


def test_a_wrong_pose_convention_fails_the_surface_test(planes):
    """The stub check: the frames' camera-to-world pose passed where the extrinsic belongs lands far away."""
    objects, r = planes
    frames = tsdf_scenes.frames_of(r)
    voxel = default_voxel(frames)
    wrong = [Frame(f.name, f.K, f.R.T, -f.R.T @ f.t, f.depth, f.color) for f in frames]
    mesh = fuse_tsdf(wrong, voxel=voxel)
    assert _median_distance(objects, mesh.vertices, voxel) > 0.5


def test_curved_surfaces_and_min_weight():
    from stereodepth.mvs import synthetic as syn

    r = syn.box_sphere_scene(n_views=5, size=(96, 72))
    tex = [syn.noise_texture(10 + k) for k in range(3)]
    objects = [syn.Plane(np.array([0.0, 0.0, -0.5]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), tex[0]),
               syn.Plane(np.array([0.0, 1.5, 0.0]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), tex[0]),
               *syn.box((-0.45, 0.1, -0.15), (0.3, 0.3, 0.35), tex[1]),
               syn.Sphere(np.array([0.45, -0.1, -0.1]), 0.4, tex[2])]
    frames = tsdf_scenes.frames_of(r)
    voxel = default_voxel(frames)
    one = fuse_tsdf(frames, voxel=voxel, color=False)
    assert one.colors is None
    assert _median_distance(objects, one.vertices, voxel) <= 0.5
    three = fuse_tsdf(frames, voxel=voxel, min_weight=3, color=False)
    assert len(three.vertices) < len(one.vertices)  # only what three frames saw


def test_block_hash_restarts_when_full(planes):
    objects, r = planes
    frames = tsdf_scenes.frames_of(r)[:2]
    voxel = default_voxel(frames)
    small = fuse_tsdf(frames, voxel=voxel, block_count=4)
    big = fuse_tsdf(frames, voxel=voxel)
    assert len(small.triangles) == len(big.triangles)


def test_bad_options_are_refused(planes):
    frames = tsdf_scenes.frames_of(planes[1])[:1]
    with pytest.raises(InvalidInputError, match="voxel"):
        fuse_tsdf(frames, voxel=0)
    with pytest.raises(InvalidInputError, match="wider than one voxel"):
        fuse_tsdf(frames, voxel=0.1, trunc=0.05)
    with pytest.raises(InvalidInputError, match="no surface"):
        far = [Frame("f", f.K, f.R, f.t, f.depth, f.color) for f in frames]
        fuse_tsdf(far, voxel=0.05, depth_max=0.1)


# --- the command on the three layouts --------------------------------------------------------------------------


def _run(args):
    return CliRunner().invoke(app, ["fuse-tsdf", *map(str, args)])


@pytest.mark.parametrize("layout", ["rgbd", "mvs", "video"])
def test_fuse_tsdf_command_on_each_layout(planes, tmp_path, layout):
    objects, r = planes
    extra = []
    if layout == "rgbd":
        folder = tsdf_scenes.write_rgbd_folder(r, tmp_path / "in")
    elif layout == "mvs":
        folder = tsdf_scenes.write_mvs_folder(r, tmp_path / "in")
    else:
        folder = tsdf_scenes.write_video_folder(r, tmp_path / "in", baseline=0.2)
        extra = ["--baseline", "0.2"]
    seq = read_sequence(folder, baseline=0.2 if layout == "video" else None)
    assert seq.kind == layout and len(seq) == 5
    voxel = default_voxel(seq)
    res = _run([folder, "-o", tmp_path / "mesh.ply", *extra])
    assert res.exit_code == 0, res.output
    v, tri = read_ply_mesh(tmp_path / "mesh.ply")
    assert len(tri) > 1000
    assert _median_distance(objects, v, voxel) <= 0.5
    assert "5 frames fused" in res.output


@pytest.mark.parametrize("fmt", ["json", "colmap", "strecha"])
def test_mvs_cameras_in_every_format_mvs_writes(planes, tmp_path, fmt):
    objects, r = planes
    seq = read_sequence(tsdf_scenes.write_mvs_folder(r, tmp_path / "in", fmt))
    assert seq.names == [f"view{k:02d}" for k in range(5)]
    for (K, R, t, size), R0, t0 in zip(seq.cameras, r.Rs, r.ts):
        np.testing.assert_allclose(K, r.K, atol=1e-6)
        np.testing.assert_allclose(R, R0, atol=1e-6)
        np.testing.assert_allclose(t, t0, atol=1e-6)
        assert size == r.size


def test_mvs_output_takes_its_photos_for_colours(planes, tmp_path):
    import cv2
    import open3d as o3d

    from stereodepth.io import write_image

    objects, r = planes
    folder = tsdf_scenes.write_mvs_folder(r, tmp_path / "in")
    photos = tmp_path / "photos"
    photos.mkdir()
    for name, img in zip(r.names, r.images):  # at twice the maps' size, as photos beside an `mvs --scale 0.5` run
        write_image(photos / name, cv2.resize(img, (2 * img.shape[1], 2 * img.shape[0])))
    res = _run([folder, "-o", tmp_path / "m.ply", "--images", photos])
    assert res.exit_code == 0, res.output
    mesh = o3d.io.read_triangle_mesh(str(tmp_path / "m.ply"))
    assert mesh.has_vertex_colors() and np.asarray(mesh.vertex_colors).std() > 0.05
    assert "--images" in _one_line(_run([folder, "-o", tmp_path / "n.ply", "--images", tmp_path / "nope"]))


def test_rgbd_depth_scale_is_applied(planes, tmp_path):
    objects, r = planes
    folder = tsdf_scenes.write_rgbd_folder(r, tmp_path / "in", depth_scale=5000.0)  # TUM's scale
    assert _run([folder, "-o", tmp_path / "m.ply", "--depth-scale", "5000"]).exit_code == 0
    v, _ = read_ply_mesh(tmp_path / "m.ply")
    assert _median_distance(objects, v, default_voxel(read_sequence(folder, depth_scale=5000.0))) <= 0.5
    exact = r.depths[0][np.isfinite(r.depths[0])]
    right = read_sequence(folder, depth_scale=5000.0).frame(0).depth
    np.testing.assert_allclose(right[np.isfinite(right)], exact, atol=1e-4)  # counts / 5000
    wrong = read_sequence(folder).frame(0).depth  # read as millimetres: 5 times deeper
    np.testing.assert_allclose(wrong[np.isfinite(wrong)], 5 * exact, atol=1e-3)


def _one_line(res):
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2, res.output
    assert len(lines) == 1 and lines[0].startswith("error:"), res.output
    return lines[0]


def test_bad_folders_are_one_line_and_write_nothing(planes, tmp_path):
    objects, r = planes
    good = tsdf_scenes.write_rgbd_folder(r, tmp_path / "good")
    out = tmp_path / "out"
    out.mkdir()
    no_pose = tsdf_scenes.write_rgbd_folder(r, tmp_path / "nopose")
    text = (no_pose / "poses.txt").read_text().splitlines()
    (no_pose / "poses.txt").write_text("\n".join(text[:-1]) + "\n")
    bad_pose = tsdf_scenes.write_rgbd_folder(r, tmp_path / "badpose")
    (bad_pose / "poses.txt").write_text("view00 1 2 3\n")
    video = tsdf_scenes.write_video_folder(r, tmp_path / "video", baseline=0.2)
    cases = {
        "does not exist": [tmp_path / "nope", "-o", out / "m.ply"],
        "no frames found": [out, "-o", out / "m.ply"],
        "has no pose for view04": [no_pose, "-o", out / "m.ply"],
        "expected 'name tx ty tz qx qy qz qw'": [bad_pose, "-o", out / "m.ply"],
        "--baseline": [video, "-o", out / "m.ply"],
        "--baseline goes with video": [good, "-o", out / "m.ply", "--baseline", "0.1"],
        "unsupported extension": [good, "-o", out / "m.obj"],
        "--voxel must be a positive": [good, "-o", out / "m.ply", "--voxel", "0"],
        "--trunc (0.01) must be wider": [good, "-o", out / "m.ply", "--voxel", "0.02", "--trunc", "0.01"],
        "--min-weight": [good, "-o", out / "m.ply", "--min-weight", "-1"],
        "given twice": [good, good, "-o", out / "m.ply"],
        "does not exist; create it": [good, "-o", out / "no" / "m.ply"],
    }
    for words, args in cases.items():
        assert words in _one_line(_run(args)), words
    assert list(out.iterdir()) == []


def test_a_failing_write_leaves_no_mesh(planes, tmp_path, monkeypatch):
    import stereodepth.interop.open3d as conv

    folder = tsdf_scenes.write_rgbd_folder(planes[1], tmp_path / "in")
    out = tmp_path / "out"
    out.mkdir()

    def broken(*args, **kwargs):
        raise InvalidInputError("disk full (test)")

    monkeypatch.setattr(conv, "to_open3d", broken)
    assert "disk full" in _one_line(_run([folder, "-o", out / "m.ply"]))
    assert list(out.iterdir()) == []
    Path(out / "m.ply").write_bytes(b"old")
    _run([folder, "-o", out / "m.ply"])
    assert (out / "m.ply").read_bytes() == b"old"  # an earlier mesh is not half-overwritten


def test_legacy_scalable_volume_is_still_broken():
    """Why fuse_tsdf uses Open3D's VoxelBlockGrid: the legacy ScalableTSDFVolume of Open3D 0.20 allocates its
    blocks from float depths divided by 1000, so a wall 2 m away at 2 cm voxels integrates nothing. When this
    fails, Open3D fixed it (docs/tsdf.md and stereodepth.interop.tsdf say otherwise)."""
    import open3d as o3d

    from stereodepth.interop.open3d import intrinsics_to_open3d, rgbd_to_open3d

    K = np.array([[100.0, 0, 49.5], [0, 100.0, 39.5], [0, 0, 1]])
    depth = (2.0 + 0.003 * np.arange(100)[None, :] + np.zeros((80, 1))).astype(np.float32)
    integration = o3d.pipelines.integration
    volume = integration.ScalableTSDFVolume(voxel_length=0.02, sdf_trunc=0.08,
                                            color_type=integration.TSDFVolumeColorType.NoColor)
    volume.integrate(rgbd_to_open3d(depth), intrinsics_to_open3d(K, (100, 80)), np.eye(4))
    assert len(volume.extract_triangle_mesh().triangles) == 0
    ours = fuse_tsdf([Frame("wall", K, np.eye(3), np.zeros(3), depth)], voxel=0.02)
    assert len(ours.triangles) > 1000
    assert abs(np.median(ours.vertices[:, 2] - (2.0 + 0.003 * (ours.vertices[:, 0] / ours.vertices[:, 2] * 100
                                                               + 49.5)))) < 0.01
