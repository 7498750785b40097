import cv2
import numpy as np
import pytest

from stereodepth.errors import InvalidInputError, StereoDepthError
from stereodepth.geometry import Camera, undistort_rectify_map
from stereodepth.geometry.camera import distort_normalized, undistort_normalized

K = np.array([[800.0, 0, 320], [0, 790, 240], [0, 0, 1]])
DIST = np.array([-0.28, 0.09, 0.0012, -0.0007, -0.01])


def test_projection_matches_opencv():
    rng = np.random.default_rng(1)
    X = np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-0.7, 0.7, 50), rng.uniform(2, 5, 50)])
    R, _ = cv2.Rodrigues(np.array([0.05, -0.02, 0.1]))
    t = np.array([0.1, -0.05, 0.3])
    ours = Camera(K, DIST).project(X, R, t)
    ref, _ = cv2.projectPoints(X, cv2.Rodrigues(R)[0], t, K, DIST)
    np.testing.assert_allclose(ours, ref[:, 0], atol=1e-9)


def test_rational_model_matches_opencv():
    dist8 = np.array([-0.2, 0.05, 0.001, 0.002, 0.01, 0.1, -0.02, 0.005])
    X = np.array([[0.3, -0.2, 1.0], [-0.4, 0.3, 1.5], [0.0, 0.0, 2.0]])
    ours = Camera(K, dist8).project(X)
    ref, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, dist8)
    np.testing.assert_allclose(ours, ref[:, 0], atol=1e-9)


def test_unproject_inverts_project():
    cam = Camera(K, DIST, (640, 480))
    u, v = np.meshgrid(np.linspace(0, 639, 9), np.linspace(0, 479, 7))
    pix = np.column_stack([u.ravel(), v.ravel()])
    xy = cam.unproject(pix)
    back = cam.project(np.column_stack([xy, np.ones(len(xy))]))
    np.testing.assert_allclose(back, pix, atol=1e-6)


def test_unproject_matches_opencv_undistort_points():
    cam = Camera(K, DIST)
    pix = np.array([[10.0, 20.0], [320.0, 240.0], [600.0, 450.0], [100.0, 400.0]])
    ref = cv2.undistortPointsIter(pix[:, None], K, DIST, None, None,
                                  (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14))[:, 0] \
        if hasattr(cv2, "undistortPointsIter") else cv2.undistortPoints(pix[:, None], K, DIST)[:, 0]
    np.testing.assert_allclose(cam.unproject(pix), ref, atol=1e-4)


def test_zero_distortion_is_identity():
    xy = np.array([[0.1, -0.2], [0.5, 0.3]])
    d = np.zeros(8)
    np.testing.assert_array_equal(distort_normalized(xy, d), xy)
    np.testing.assert_array_equal(undistort_normalized(xy, d), xy)


def test_undistort_rectify_map_matches_opencv():
    cam = Camera(K, DIST, (640, 480))
    R, _ = cv2.Rodrigues(np.array([0.01, -0.03, 0.005]))
    K_new = np.array([[780.0, 0, 330], [0, 780, 236], [0, 0, 1]])
    mx, my = undistort_rectify_map(cam, R, K_new, (640, 480))
    rx, ry = cv2.initUndistortRectifyMap(K, DIST, R, K_new, (640, 480), cv2.CV_32FC1)
    inside = (rx > 0) & (rx < 639) & (ry > 0) & (ry < 479)
    assert inside.mean() > 0.9
    assert np.abs(mx - rx)[inside].max() < 1e-3
    assert np.abs(my - ry)[inside].max() < 1e-3


def test_inputs_are_not_modified():
    Kc, dc = K.copy(), DIST.copy()
    pix = np.array([[100.0, 200.0]])
    pc = pix.copy()
    Camera(Kc, dc).unproject(pix)
    np.testing.assert_array_equal(Kc, K)
    np.testing.assert_array_equal(dc, DIST)
    np.testing.assert_array_equal(pix, pc)


@pytest.mark.parametrize("bad", [np.eye(2), np.array([[-1.0, 0, 0], [0, 1, 0], [0, 0, 1]]),
                                 np.array([[1.0, 0, 0], [0, 1, 0], [0, 1, 1]])])
def test_bad_intrinsics_are_rejected(bad):
    with pytest.raises(InvalidInputError, match="K must"):
        Camera(bad)


def test_bad_distortion_and_points_are_rejected():
    with pytest.raises(InvalidInputError, match="4, 5 or 8"):
        Camera(K, [0.1, 0.2, 0.3])
    with pytest.raises(InvalidInputError, match=r"\(N, 2\)"):
        Camera(K).unproject(np.zeros((3, 3)))
    with pytest.raises(InvalidInputError, match="behind the camera"):
        Camera(K).project(np.array([[0.0, 0.0, -1.0]]))


@pytest.mark.parametrize("value, words", [
    (np.eye(3)[:2], ["must be a 3x3 matrix", "(2, 3)"]),
    ([[500.0, 0, 16], [0, np.nan, 12], [0, 0, 1]], ["holds nan at [1, 1]", "(and 0 more", "finite 3x3"]),
    ([[np.inf, 0, 16], [0, np.nan, 12], [0, 0, 1]], ["holds inf at [0, 0]", "(and 1 more"]),
])
def test_a_matrix_check_says_whether_the_shape_or_a_value_is_wrong(value, words):
    from stereodepth.geometry.camera import as_intrinsics

    with pytest.raises(InvalidInputError) as info:
        as_intrinsics(value)
    for word in words:
        assert word in str(info.value)
    if "nan" in str(info.value) or "inf" in str(info.value):
        assert "got shape" not in str(info.value)  # it said "got shape (3, 3)" for a NaN


def test_nan_in_a_scene_camera_is_named_as_such(tmp_path):
    import json

    from stereodepth.mvs.scene_json import read_scene_json

    view = {"name": "a.png", "K": [[100.0, 0, 20], [0, 100.0, 15], [0, 0, 1]], "R": np.eye(3).tolist(),
            "t": [0.0, 0.0, 0.0], "size": [40, 30]}
    bad = dict(view, name="b.png", R=[[1.0, 0, 0], [0, float("nan"), 0], [0, 0, 1]])
    for name in ("a.png", "b.png"):
        cv2.imwrite(str(tmp_path / name), np.zeros((30, 40), np.uint8))
    (tmp_path / "scene.json").write_text(json.dumps({"images": ".", "views": [view, bad]}))
    with pytest.raises(StereoDepthError) as info:
        read_scene_json(tmp_path / "scene.json")
    assert "R holds nan at [1, 1]" in str(info.value) and "got shape" not in str(info.value)
