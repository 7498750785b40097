"""Open3D interop (the open3d extra): every conversion both ways, with the conventions that differ checked
against Open3D's own behaviour (NaN against 0, scene units against depth_scale, the camera frame), so that an
identity conversion fails."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import tsdf_scenes
from stereodepth.errors import InvalidInputError, MissingExtraError
from stereodepth.geometry.camera import Camera
from stereodepth.mvs import synthetic as syn
from stereodepth.mvs.fusion import PointCloud

o3d = pytest.importorskip("open3d", reason="the open3d extra is not installed")

from stereodepth.interop import from_open3d, to_open3d  # noqa: E402
from stereodepth.interop.frames import pose_to_rt, read_poses, rt_to_pose, write_poses  # noqa: E402
from stereodepth.interop.open3d import Mesh, depth_to_open3d, rgbd_to_open3d  # noqa: E402


@pytest.fixture(scope="module")
def view():
    """A ray-cast view with its exact depth (NaN where the ray hits nothing)."""
    objects, r = tsdf_scenes.planes_sequence(n_views=2, size=(48, 36))
    scene = syn.as_scene(r)
    return scene.views[1], np.where(np.isfinite(r.depths[1]), r.depths[1], np.nan).astype(np.float32)


def test_cloud_colours_and_normals_round_trip():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(50, 3)).astype(np.float32)
    nrm = rng.normal(size=(50, 3)).astype(np.float32)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    col = rng.integers(0, 256, (50, 3)).astype(np.uint8)
    pcd = to_open3d(PointCloud(pts, nrm, col, np.ones(50, np.int64)))
    assert isinstance(pcd, o3d.geometry.PointCloud)
    np.testing.assert_allclose(np.asarray(pcd.colors), col / 255.0)  # Open3D's colours are floats in [0, 1]
    back = from_open3d(pcd)
    assert back.colors.dtype == np.uint8
    np.testing.assert_array_equal(back.colors, col)
    np.testing.assert_allclose(back.points, pts)
    np.testing.assert_allclose(back.normals, nrm, atol=1e-7)
    bare = from_open3d(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.astype(np.float64))))
    assert bare.colors is None and bare.normals is None


def test_cloud_from_open3d_keeps_its_colours():
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.zeros((2, 3))))
    pcd.colors = o3d.utility.Vector3dVector(np.array([[1.0, 0.5, 0.0], [0.2, 0.4, 0.6]]))
    np.testing.assert_array_equal(from_open3d(pcd).colors, [[255, 128, 0], [51, 102, 153]])


def test_mesh_round_trip():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    tri = np.array([[0, 1, 2], [0, 1, 3]])
    col = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 20, 30]], np.uint8)
    m = to_open3d(Mesh(v, tri, col))
    assert isinstance(m, o3d.geometry.TriangleMesh)
    np.testing.assert_allclose(np.asarray(m.vertex_colors)[3], [10 / 255, 20 / 255, 30 / 255])
    back = from_open3d(m)
    np.testing.assert_array_equal(back.vertices, v)
    np.testing.assert_array_equal(back.triangles, tri)
    np.testing.assert_array_equal(back.colors, col)
    plain = from_open3d(to_open3d((v, tri)))  # the pair read_ply_mesh returns
    assert plain.colors is None and len(plain.triangles) == 2
    with pytest.raises(InvalidInputError, match="triangle indices"):
        to_open3d((v, np.array([[0, 1, 4]])))


def test_depth_nan_becomes_zero_and_back():
    z = np.array([[1.5, np.nan], [2.25, 0.75]], np.float32)
    img = to_open3d(z)
    a = np.asarray(img)
    assert a.dtype == np.float32 and a[0, 1] == 0 and not np.isnan(a).any()  # Open3D's "no depth" is 0
    back = from_open3d(img)
    assert np.isnan(back[0, 1])
    np.testing.assert_array_equal(back[~np.isnan(back)], z[~np.isnan(z)])


def test_depth_scale_writes_sensor_counts_that_open3d_reads_as_the_same_depth():
    z = np.array([[1.234, np.nan], [0.5, 2.0]], np.float32)
    img = depth_to_open3d(z, depth_scale=1000.0)
    counts = np.asarray(img)
    assert counts.dtype == np.uint16
    np.testing.assert_array_equal(counts, [[1234, 0], [500, 2000]])
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(  # Open3D's own reading of those counts
        o3d.geometry.Image(np.zeros((2, 2, 3), np.uint8)), img, depth_scale=1000.0, depth_trunc=10.0,
        convert_rgb_to_intensity=False)
    np.testing.assert_allclose(np.asarray(rgbd.depth), np.nan_to_num(z), atol=1e-6)
    back = from_open3d(img)  # uint16: divided by the default 1000
    np.testing.assert_allclose(back, z, atol=1e-6)
    np.testing.assert_allclose(from_open3d(img, depth_scale=5000.0)[0, 0], 1234 / 5000)  # TUM's scale
    with pytest.raises(InvalidInputError, match="uint16"):
        depth_to_open3d(np.full((2, 2), 70.0), depth_scale=1000.0)  # 70 m in mm does not fit


def test_rgbd_round_trip_with_colour(view):
    v, z = view
    img = v.image()
    rgbd = to_open3d(z, color=img)
    assert isinstance(rgbd, o3d.geometry.RGBDImage)
    depth, color = from_open3d(rgbd)
    np.testing.assert_array_equal(np.isnan(depth), np.isnan(z))
    np.testing.assert_allclose(depth[~np.isnan(z)], z[~np.isnan(z)], rtol=1e-6)
    np.testing.assert_array_equal(color, img)
    far = from_open3d(rgbd_to_open3d(z, img, depth_max=float(np.nanmedian(z))))[0]
    assert np.isnan(far[z > np.nanmedian(z)]).all()


def test_intrinsics_round_trip_and_refusals():
    K = np.array([[500.0, 0, 319.5], [0, 510.0, 239.5], [0, 0, 1]])
    intr = to_open3d(Camera(K, size=(640, 480)))
    assert isinstance(intr, o3d.camera.PinholeCameraIntrinsic)
    assert (intr.width, intr.height) == (640, 480)
    back = from_open3d(intr)
    np.testing.assert_array_equal(back.K, K)
    assert back.size == (640, 480)
    skew = K.copy()
    skew[0, 1] = 2.0
    with pytest.raises(InvalidInputError, match="skew"):
        to_open3d(Camera(skew, size=(640, 480)))
    with pytest.raises(InvalidInputError, match="distortion"):
        to_open3d(Camera(K, dist=[0.1, 0, 0, 0, 0], size=(640, 480)))


def test_open3d_back_projects_our_depth_to_our_world_points(view):
    """The camera frame: Open3D's own back-projection with our converted intrinsic and extrinsic lands on the
    points that View.backproject gives (the pose inverse instead of the extrinsic, or another pixel origin,
    would not)."""
    v, z = view
    params = to_open3d(v)
    pcd = o3d.geometry.PointCloud.create_from_depth_image(to_open3d(z), params.intrinsic, params.extrinsic,
                                                          depth_scale=1.0, depth_trunc=1e9, stride=1)
    ours = v.backproject(np.where(np.isnan(z), np.nan, z).astype(np.float64))
    ours = ours[np.isfinite(z)]
    theirs = np.asarray(pcd.points)
    assert len(theirs) == len(ours)
    np.testing.assert_allclose(theirs, ours, atol=1e-5)
    camera, R, t = from_open3d(params)
    np.testing.assert_allclose(R, v.R)
    np.testing.assert_allclose(t, v.t)
    np.testing.assert_allclose(camera.K, v.K)


def test_tum_pose_is_the_camera_to_world_inverse(tmp_path):
    R, t = syn.look_at((1.0, -3.0, 0.5), (0, 0, 0))
    C, q = rt_to_pose(R, t)
    np.testing.assert_allclose(C, [1.0, -3.0, 0.5])  # a TUM position is the camera centre
    R2, t2 = pose_to_rt(C, q)
    np.testing.assert_allclose(R2, R, atol=1e-12)
    np.testing.assert_allclose(t2, t, atol=1e-12)
    write_poses(tmp_path / "poses.txt", ["a"], [R], [t])
    words = (tmp_path / "poses.txt").read_text().splitlines()[1].split()
    np.testing.assert_allclose([float(w) for w in words[1:4]], [1.0, -3.0, 0.5])
    Ra, ta = read_poses(tmp_path / "poses.txt")["a"]
    np.testing.assert_allclose(Ra, R, atol=1e-9)
    np.testing.assert_allclose(ta, t, atol=1e-9)
    # a hand value: a camera at (0, 0, 2) turned 90 degrees about z (qz = sin 45, qw = cos 45)
    Rh, th = pose_to_rt([0, 0, 2.0], [0, 0, np.sqrt(0.5), np.sqrt(0.5)])
    np.testing.assert_allclose(Rh @ [1.0, 0, 0], [0, -1, 0], atol=1e-12)  # world x is camera -y
    np.testing.assert_allclose(th, [0, 0, -2.0], atol=1e-12)


def test_missing_extra_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "open3d", None)
    with pytest.raises(MissingExtraError, match=r"stereodepth\[open3d\]"):
        to_open3d(np.zeros((3, 3)))


def test_importing_the_package_needs_no_extra(monkeypatch):
    import importlib

    import stereodepth.interop as interop

    monkeypatch.setitem(sys.modules, "open3d", None)
    importlib.reload(interop)
    assert callable(interop.to_open3d)


def test_unknown_objects_are_refused():
    with pytest.raises(InvalidInputError, match="to_open3d takes"):
        to_open3d(np.zeros((2, 2, 2)))
    with pytest.raises(InvalidInputError, match="from_open3d takes"):
        from_open3d("cloud.ply")
