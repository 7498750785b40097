"""Scene model and readers: hand-written files with known answers, the shared scenes, round trips, bad input."""

import struct

import numpy as np
import pytest

from mvs_scenes import as_scene, planes_scene
from stereodepth.errors import FileFormatError, InvalidInputError
from stereodepth.geometry.camera import Camera
from stereodepth.mvs import Scene, View, detect_format, read_scene, write_cameras
from stereodepth.mvs.colmap import quaternion_to_rotation, read_colmap, rotation_to_quaternion, write_colmap_text
from stereodepth.mvs.view_selection import select_source_views

K = np.array([[500.0, 0, 319.5], [0, 510.0, 239.5], [0, 0, 1]])


def _rot(ax, ay, az):
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    return (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
            @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]))


def _write_png(path, w=64, h=48):
    import cv2
    cv2.imwrite(str(path), np.full((h, w, 3), 100, np.uint8))


@pytest.fixture()
def small_scene():
    views = tuple(View(f"im{k}.png", Camera(K, size=(640, 480)), _rot(0.1 * k, -0.2 * k, 0.05), [0.3 * k, -0.1, 2.0],
                       pixels=np.zeros((480, 640, 3), np.uint8)) for k in range(3))
    return Scene(views, points=np.array([[0.1, 0.2, 3.0], [-0.3, 0.1, 4.0], [0.0, 0.0, 5.0]]), format="memory")


def test_strecha_hand_written(tmp_path):
    (tmp_path / "images").mkdir(); (tmp_path / "cameras").mkdir()
    R_cw = _rot(0.2, 0.4, -0.3)
    C = np.array([1.0, -2.0, 0.5])
    for k in range(2):
        _write_png(tmp_path / "images" / f"{k:04d}.png")
        text = "500 0 31.5\n0 500 23.5\n0 0 1\n0 0 0\n" + "\n".join(" ".join(map(str, r)) for r in R_cw) + \
               "\n" + " ".join(map(str, C + k)) + "\n64 48\n"
        (tmp_path / "cameras" / f"{k:04d}.png.camera").write_text(text)
    scene = read_scene(tmp_path)
    assert scene.format == "strecha" and len(scene) == 2
    v = scene.views[0]
    np.testing.assert_allclose(v.center, C, atol=1e-12)
    X = np.array([[0.3, 0.1, 4.0]])
    expect = np.array([[500, 0, 31.5], [0, 500, 23.5], [0, 0, 1]]) @ (R_cw.T @ (X[0] - C))
    uv, z = v.project(X)
    np.testing.assert_allclose(uv[0], expect[:2] / expect[2])
    np.testing.assert_allclose(z[0], expect[2])
    # wrong number of values: one line short
    (tmp_path / "cameras" / "0001.png.camera").write_text(text.rsplit("\n", 2)[0])
    with pytest.raises(FileFormatError, match="26 numbers"):
        read_scene(tmp_path)


def test_strecha_orphans(tmp_path):
    (tmp_path / "images").mkdir(); (tmp_path / "cameras").mkdir()
    _write_png(tmp_path / "images" / "a.png"); _write_png(tmp_path / "images" / "b.png")
    (tmp_path / "cameras" / "a.png.camera").write_text("1")
    with pytest.raises(InvalidInputError, match="images without cameras: b.png"):
        read_scene(tmp_path)


def test_strecha_shared(data_root):
    scene = read_scene(data_root / "mvs" / "strecha_fountain_P11")
    assert len(scene) == 11 and scene.views[0].size == (1536, 1024)
    np.testing.assert_allclose(scene.views[0].center, [-7.28137, -7.57667, 0.204446], atol=1e-5)
    half = scene.scaled(0.5)
    np.testing.assert_allclose(half.views[0].K[0, 2], (760.095 + 0.5) * 0.5 - 0.5)
    assert half.views[0].image().shape == (512, 768, 3)
    # neighbouring views are chosen for the middle view
    assert set(select_source_views(half.with_depth_range(3, 20), 5, k=2)) <= {3, 4, 6, 7}
    # the far background at the end of the sequence is seen only by views 8, 9 and 10: the sources of each of
    # the last two include the other (by score alone, neighbour 9 ranked 5th for view 10, and 10 5th for 9)
    wide = half.with_depth_range(4.09, 39.1)
    assert 9 in select_source_views(wide, 10, k=4) and 10 in select_source_views(wide, 9, k=4)


def test_middlebury_hand_written_and_shared(tmp_path, data_root):
    R = _rot(0.1, 0.2, 0.3)
    rows = []
    for k in range(2):
        _write_png(tmp_path / f"v{k}.png")
        rows.append(f"v{k}.png " + " ".join(map(str, np.concatenate([K.ravel(), R.ravel(), [k, 0, 1]]))))
    (tmp_path / "toy_par.txt").write_text("2\n" + "\n".join(rows) + "\n")
    scene = read_scene(tmp_path)
    assert scene.format == "middlebury"
    np.testing.assert_allclose(scene.views[1].P, K @ np.hstack([R, [[1], [0], [1]]]))
    assert scene.views[0].size == (64, 48)
    (tmp_path / "toy_par.txt").write_text("2\n" + rows[0] + "\n" + rows[1].rsplit(" ", 1)[0] + "\n")
    with pytest.raises(FileFormatError, match="21 numbers"):
        read_scene(tmp_path)
    (tmp_path / "toy_par.txt").write_text("2\n" + "\n".join(rows) + "\n")
    _write_png(tmp_path / "v2.png")
    with pytest.raises(InvalidInputError, match="images without cameras in toy_par.txt: v2.png"):
        read_scene(tmp_path)
    temple = read_scene(data_root / "middlebury_mview" / "templeSparseRing")
    assert len(temple) == 16 and temple.views[0].size == (640, 480)
    # a ring around the object: every camera looks at the centroid of the centres' ring
    centre = np.mean([v.center for v in temple.views], axis=0)
    for v in temple.views:
        uv, _ = v.project(centre[None])
        assert 0 <= uv[0, 0] < 640 and 0 <= uv[0, 1] < 480


def test_quaternion_round_trip():
    for angles in [(0, 0, 0), (3.1, 0.2, -0.4), (0.5, 3.0, 1.0), (np.pi, 0, 0)]:
        R = _rot(*angles)
        np.testing.assert_allclose(quaternion_to_rotation(rotation_to_quaternion(R)), R, atol=1e-12)


def test_colmap_text_round_trip(tmp_path, small_scene):
    write_colmap_text(small_scene, tmp_path / "sparse" / "0")
    (tmp_path / "images").mkdir()
    for v in small_scene.views:
        _write_png(tmp_path / "images" / v.name, 640, 480)
    assert detect_format(tmp_path) == "colmap"
    back = read_scene(tmp_path)
    for a, b in zip(small_scene.views, back.views):
        np.testing.assert_allclose(a.P, b.P, atol=1e-9)
        assert a.size == b.size
    np.testing.assert_allclose(back.points, small_scene.points)
    # COLMAP's pixel centres sit at +0.5
    assert "PINHOLE 640 480 500 510 320 240" in (tmp_path / "sparse" / "0" / "cameras.txt").read_text()


def test_colmap_binary(tmp_path):
    model = tmp_path / "sparse"
    model.mkdir(parents=True); (tmp_path / "images").mkdir()
    _write_png(tmp_path / "images" / "a.png"); _write_png(tmp_path / "images" / "b.png")
    cams = struct.pack("<Q", 1) + struct.pack("<iiQQ", 7, 0, 64, 48) + struct.pack("<3d", 60.0, 32.0, 24.0)
    (model / "cameras.bin").write_bytes(cams)
    q = rotation_to_quaternion(_rot(0.1, 0.2, 0.3))
    ims = struct.pack("<Q", 2)
    for k, name in enumerate(["a.png", "b.png"]):
        ims += struct.pack("<i4d3di", k + 1, *q, k, 0.0, 1.0, 7) + name.encode() + b"\0"
        ims += struct.pack("<Q", 1) + struct.pack("<ddq", 1.0, 2.0, -1)
    (model / "images.bin").write_bytes(ims)
    pts = struct.pack("<Q", 1) + struct.pack("<Q3d3BdQ", 1, 0.5, 0.5, 3.0, 1, 2, 3, 0.1, 1) + struct.pack("<ii", 1, 0)
    (model / "points3D.bin").write_bytes(pts)
    scene = read_colmap(tmp_path)
    np.testing.assert_allclose(scene.views[0].K, [[60, 0, 31.5], [0, 60, 23.5], [0, 0, 1]])
    np.testing.assert_allclose(scene.views[1].t, [1, 0, 1])
    np.testing.assert_allclose(scene.points, [[0.5, 0.5, 3.0]])
    (model / "images.bin").write_bytes(ims[:-10])
    with pytest.raises(FileFormatError, match="truncated"):
        read_colmap(tmp_path)


def test_json_and_camera_writers(tmp_path, small_scene):
    for fmt in ("json", "strecha", "middlebury", "colmap"):
        out = write_cameras(small_scene, tmp_path / fmt, fmt)
        assert any(out.iterdir())
    (tmp_path / "json" / "im0.png").write_bytes(b"")
    for v in small_scene.views:
        _write_png(tmp_path / "json" / v.name, 640, 480)
    back = read_scene(tmp_path / "json")
    assert back.format == "json"
    for a, b in zip(small_scene.views, back.views):
        np.testing.assert_allclose(a.P, b.P)
    (tmp_path / "json" / "scene.json").write_text('{"views": [{"name": "im0.png"}]}')
    with pytest.raises(FileFormatError, match="needs name, K"):
        read_scene(tmp_path / "json")


def test_scaling_pixel_centres():
    r = planes_scene(n_views=2, size=(64, 48))
    scene = as_scene(r)
    half = scene.scaled(0.5)
    v, h = scene.views[0], half.views[0]
    assert h.size == (32, 24) and h.image().shape == (24, 32, 3)
    np.testing.assert_allclose(h.K[0, 2], (v.K[0, 2] + 0.5) / 2 - 0.5)
    np.testing.assert_allclose(h.K[0, 0], v.K[0, 0] / 2)
    # the same 3-D point lands at the pixel-centre-consistent place
    X = np.array([[0.1, 0.2, 0.0]])
    np.testing.assert_allclose(h.project(X)[0], (v.project(X)[0] + 0.5) / 2 - 0.5)


def test_depth_range(small_scene):
    near, far = small_scene.depth_range_of(0, margin=0.0)
    z = small_scene.views[0].project(small_scene.points)[1]
    assert near == pytest.approx(np.percentile(z, 1)) and far == pytest.approx(np.percentile(z, 99))
    for bad in [(0, 1), (2, 1), (-1, 3), (1, float("nan"))]:
        with pytest.raises(InvalidInputError, match="0 < near < far"):
            small_scene.with_depth_range(*bad)


def test_bad_scenes(small_scene):
    with pytest.raises(InvalidInputError, match="at least two views"):
        Scene(small_scene.views[:1])
    with pytest.raises(InvalidInputError, match="rotation"):
        View("x", Camera(K, size=(640, 480)), np.eye(3) * 2, [0, 0, 0], pixels=np.zeros((2, 2)))


def test_view_selection_excludes_zero_baseline_and_no_overlap():
    r = planes_scene(n_views=4, size=(64, 48))
    scene = as_scene(r)
    twin = View("twin.png", scene.views[0].camera, scene.views[0].R, scene.views[0].t, pixels=r.images[0])
    away = View("away.png", scene.views[0].camera, np.diag([-1.0, 1, -1]) @ scene.views[0].R,
                np.diag([-1.0, 1, -1]) @ scene.views[0].t, pixels=r.images[0])
    s2 = Scene(scene.views + (twin, away), depth_range=scene.depth_range)
    chosen = select_source_views(s2, 0, k=10)
    assert sorted(chosen) == [1, 2, 3]  # neither the twin (4) nor the one facing away (5)
    s3 = Scene((scene.views[0], twin), depth_range=scene.depth_range)
    with pytest.raises(InvalidInputError, match="no source view"):
        select_source_views(s3, 0)


def test_triangulated_features_lie_on_the_surface():
    from stereodepth.mvs.sparse import triangulate_features, with_sparse_points

    r = planes_scene(n_views=3, size=(256, 192))
    scene = as_scene(r, depth_range=False)
    obs = triangulate_features(scene, pairs=[(1, 0), (1, 2)])
    assert len(obs.points) > 50
    _, z = scene.views[1].project(obs.points)
    q = np.round(obs.pixel).astype(int)
    gt = r.depths[1][q[:, 1], q[:, 0]]
    rel = np.abs(z - gt) / gt
    assert np.median(rel) < 0.003 and np.mean(rel < 0.02) > 0.9
    near, far = with_sparse_points(scene).depth_range_of(1, margin=0.0)
    assert 0.95 * r.depths[1].min() < near < far < 1.05 * r.depths[1].max()


def test_gray_image_is_the_channel_mean_on_0_1_for_every_dtype():
    from stereodepth.mvs.scene import gray_image

    rgb = np.array([[[255, 0, 0], [30, 60, 90]]], np.uint8).repeat(8, axis=0).repeat(4, axis=1)
    want = np.array([85.0, 60.0], np.float32).repeat(4)[None].repeat(8, axis=0) / 255
    for img in (rgb, rgb.astype(np.uint16) * 257, rgb.astype(np.float32) / 255, rgb.astype(np.float64) / 255):
        g = gray_image(img)
        assert g.dtype == np.float32 and g.shape == (8, 8)
        np.testing.assert_allclose(g, want, atol=1e-6)
    np.testing.assert_allclose(gray_image(rgb[:, :, 1]), rgb[:, :, 1] / 255, atol=1e-7)
