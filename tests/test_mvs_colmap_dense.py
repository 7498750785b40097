"""COLMAP dense workspace: the array format by hand, write/read round trip, COLMAP's own stereo_fusion on our exact
depth maps gives points on the exact surface; bad input."""

import struct

import numpy as np
import pytest

from mvs_scenes import as_scene, planes_scene
from stereodepth.errors import FileFormatError, InvalidInputError
from stereodepth.geometry.camera import Camera
from stereodepth.mvs.colmap_dense import (colmap_stereo_fusion, read_colmap_array, read_colmap_workspace,
                                          write_colmap_array, write_colmap_workspace)
from stereodepth.mvs.maps import DepthMap, NormalMap, depth_maps_of
from stereodepth.geometry.normals import normals_from_depth
from stereodepth.mvs.scene import Scene, View


@pytest.fixture(scope="module")
def rendered():
    return planes_scene(n_views=5, size=(128, 96))


def _maps(r):
    scene = as_scene(r)
    depths = [DepthMap(v, np.where(np.isfinite(d), d, np.nan)) for v, d in zip(scene.views, r.depths)]
    normals = [NormalMap(v, normals_from_depth(v.K, d.depth)) for v, d in zip(scene.views, depths)]
    return scene, depths, normals


def test_array_layout_by_hand(tmp_path):
    a = np.arange(2 * 3 * 2, dtype=np.float32).reshape(2, 3, 2)  # (H=2, W=3, C=2)
    write_colmap_array(tmp_path / "a.bin", a)
    raw = (tmp_path / "a.bin").read_bytes()
    assert raw.startswith(b"3&2&2&")
    body = struct.unpack("<12f", raw[6:])
    # value (row, col, c) at c*W*H + row*W + col
    assert body[1 * 6 + 1 * 3 + 2] == a[1, 2, 1] and body[0 * 6 + 0 * 3 + 1] == a[0, 1, 0]
    np.testing.assert_array_equal(read_colmap_array(tmp_path / "a.bin"), a)
    write_colmap_array(tmp_path / "b.bin", a[..., 0])
    assert read_colmap_array(tmp_path / "b.bin").shape == (2, 3)
    (tmp_path / "c.bin").write_bytes(b"3&2&1&" + b"\0" * 8)
    with pytest.raises(FileFormatError, match="header says 3x2x1"):
        read_colmap_array(tmp_path / "c.bin")
    (tmp_path / "d.bin").write_bytes(b"garbage")
    with pytest.raises(FileFormatError, match="not a COLMAP array"):
        read_colmap_array(tmp_path / "d.bin")


def test_workspace_round_trip(tmp_path, rendered):
    scene, depths, normals = _maps(rendered)
    ws = write_colmap_workspace(scene, depths, normals, tmp_path / "ws")
    for sub in ("images/view00.png", "sparse/cameras.txt", "stereo/depth_maps/view00.png.geometric.bin",
                "stereo/normal_maps/view03.png.geometric.bin", "stereo/patch-match.cfg", "stereo/fusion.cfg"):
        assert (ws / sub).is_file(), sub
    assert (ws / "stereo" / "patch-match.cfg").read_text().splitlines()[:2] == ["view00.png", "__auto__, 20"]
    back = read_colmap_workspace(ws)
    assert [d.name for d in back.depth_maps] == rendered.names
    for d0, d1, n0, n1, v0 in zip(depths, back.depth_maps, normals, back.normal_maps, scene.views):
        np.testing.assert_allclose(d1.view.K, v0.K, atol=1e-12)  # the dense pixel convention both ways
        np.testing.assert_allclose(d1.view.R, v0.R, atol=1e-12)
        np.testing.assert_array_equal(np.isnan(d1.depth), np.isnan(d0.depth))
        np.testing.assert_allclose(d1.depth, d0.depth, rtol=1e-7)
        np.testing.assert_allclose(n1.normal, n0.normal, atol=1e-7)
    np.testing.assert_array_equal(back.scene.views[1].image(), scene.views[1].image())


def test_colmap_fusion_of_our_maps_lies_on_the_surface(tmp_path, rendered):
    pytest.importorskip("pycolmap")
    scene, depths, normals = _maps(rendered)
    ws = write_colmap_workspace(scene, depths, normals, tmp_path / "ws")
    cloud = colmap_stereo_fusion(ws)
    assert len(cloud) > 2000 and (cloud.support >= 2).all()
    # every fused point, seen from each view, against the exact rendered depth at its pixel
    rel = []
    for v, d in zip(scene.views, rendered.depths):
        uv, z = v.project(cloud.points.astype(np.float64))
        q = np.round(uv).astype(int)
        ok = (q[:, 0] >= 0) & (q[:, 0] < 128) & (q[:, 1] >= 0) & (q[:, 1] < 96)
        rel.append(np.abs(d[q[ok, 1], q[ok, 0]] - z[ok]) / z[ok])
    rel = np.concatenate(rel)
    # a half-pixel error in the camera (COLMAP's sparse convention in the dense stage) gives 8e-4 here
    assert np.median(rel) < 4e-4 and np.mean(rel < 0.005) > 0.97, (np.median(rel), np.mean(rel < 0.005))
    n_world = (cloud.normals.astype(np.float64) * (scene.views[2].center - cloud.points)).sum(axis=1)
    assert np.mean(n_world > 0) > 0.95  # normals face the cameras


def test_colmap_fusion_rejects_wrong_depth(tmp_path, rendered):
    pytest.importorskip("pycolmap")
    scene, depths, _ = _maps(rendered)
    rng = np.random.default_rng(0)
    noisy = [DepthMap(d.view, d.depth * rng.uniform(0.8, 1.2, d.depth.shape)) for d in depths]
    ws = write_colmap_workspace(scene, noisy, None, tmp_path / "ws")
    assert len(colmap_stereo_fusion(ws)) < 0.1 * len(colmap_stereo_fusion(
        write_colmap_workspace(scene, depths, None, tmp_path / "ok")))


def test_bad_input(tmp_path, rendered):
    scene, depths, normals = _maps(rendered)
    with pytest.raises(InvalidInputError, match="does not belong"):
        write_colmap_workspace(scene.scaled(0.5), depths, None, tmp_path / "ws")
    assert not (tmp_path / "ws").exists() and list(tmp_path.iterdir()) == []
    bent = View("x.png", Camera(scene.views[0].K, [-0.1, 0, 0, 0], (128, 96)), np.eye(3), np.zeros(3),
                pixels=rendered.images[0])
    s2 = Scene((bent, *scene.views[1:]))
    with pytest.raises(InvalidInputError, match="undistort the scene first"):
        write_colmap_workspace(s2, depth_maps_of(s2, {0: depths[0].depth}), None, tmp_path / "ws")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InvalidInputError, match="photometric or geometric"):
        write_colmap_workspace(scene, depths, None, tmp_path / "ws", kind="raw")
    with pytest.raises(InvalidInputError, match="is \\(10, 10\\)"):
        DepthMap(scene.views[0], np.zeros((10, 10)))
    with pytest.raises(FileFormatError, match="not a COLMAP dense workspace"):
        colmap_stereo_fusion(tmp_path)


def test_arrays_agree_with_colmaps_own_reader_and_writer(tmp_path):
    pycolmap = pytest.importorskip("pycolmap")
    rng = np.random.default_rng(5)
    depth = rng.uniform(1, 5, (7, 9)).astype(np.float32)
    normal = rng.normal(size=(7, 9, 3)).astype(np.float32)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    write_colmap_array(tmp_path / "d.bin", depth)
    write_colmap_array(tmp_path / "n.bin", normal)
    d, n = pycolmap.DepthMap(), pycolmap.NormalMap()
    d.read(tmp_path / "d.bin")
    n.read(tmp_path / "n.bin")
    np.testing.assert_array_equal(d.to_array(), depth)
    # pycolmap's NormalMap.to_array / from_array copy Mat's buffer (channel planes, mat.h's Get(row, col, c) at
    # c·W·H + row·W + col) into an (H, W, 3) array as it lies, without reordering: the planes, seen as (H, W, 3)
    planes = lambda a: np.ascontiguousarray(a.transpose(2, 0, 1)).reshape(a.shape)  # noqa: E731
    np.testing.assert_array_equal(n.to_array(), planes(normal))
    # and COLMAP's writer, read by ours: what COLMAP's patch_match_stereo leaves in stereo/depth_maps
    pycolmap.DepthMap.from_array(depth[::-1].copy(), 0.5, 6.0).write(tmp_path / "c.bin")
    pycolmap.NormalMap.from_array(planes(normal[:, ::-1])).write(tmp_path / "cn.bin")
    np.testing.assert_array_equal(read_colmap_array(tmp_path / "c.bin"), depth[::-1])
    np.testing.assert_array_equal(read_colmap_array(tmp_path / "cn.bin"), normal[:, ::-1])


def test_poisson_mesh_of_colmaps_fused_cloud(tmp_path, rendered):
    pytest.importorskip("pycolmap")
    from stereodepth.io.ply import read_ply_mesh
    from stereodepth.mvs.mesh import poisson_mesh

    scene, depths, normals = _maps(rendered)
    ws = write_colmap_workspace(scene, depths, normals, tmp_path / "ws")
    colmap_stereo_fusion(ws)
    vertices, faces = read_ply_mesh(poisson_mesh(ws / "fused.ply", tmp_path / "mesh.ply", depth=6, trim=0))
    assert len(faces) > 100
    v = scene.views[2]
    uv, z = v.project(vertices)
    q = np.round(uv).astype(int)
    ok = (q[:, 0] >= 0) & (q[:, 0] < 128) & (q[:, 1] >= 0) & (q[:, 1] < 96) & (z > 0)
    gt = rendered.depths[2][q[ok, 1], q[ok, 0]]
    assert np.median(np.abs(gt - z[ok]) / z[ok]) < 0.01  # the mesh lies on the planes


def test_reads_maps_smaller_than_their_images(tmp_path, rendered):
    pycolmap = pytest.importorskip("pycolmap")
    scene, depths, normals = _maps(rendered)
    ws = write_colmap_workspace(scene, depths, normals, tmp_path / "ws")
    half = np.ascontiguousarray(np.nan_to_num(depths[1].depth, nan=0.0)[::2, ::2])
    pycolmap.DepthMap.from_array(half, 0.1, 10.0).write(ws / "stereo" / "depth_maps" / "view01.png.geometric.bin")
    back = read_colmap_workspace(ws)
    d = next(m for m in back.depth_maps if m.name == "view01.png")
    assert d.depth.shape == (48, 64) and d.view.size == (64, 48)
    np.testing.assert_allclose(d.view.K[0], scene.views[1].K[0] * 0.5)  # COLMAP's fusion scales K's rows
    np.testing.assert_allclose(d.view.K[1, 1:], scene.views[1].K[1, 1:] * 0.5)
