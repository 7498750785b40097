"""``stereodepth sfm``: cameras from four fountain-P11 photos agree with Strecha's exact ones after a similarity;
the summary, the model our reader and COLMAP read, the picture; bad input gives one line and writes nothing;
Umeyama by hand; the matcher rule."""

import shutil

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from stereodepth.cli.app import app
from stereodepth.errors import InvalidInputError
from stereodepth.sfm import centre_residual, umeyama
from stereodepth.sfm.inputs import Photos, choose_matcher, looks_sequential

NAMES = ("0003.jpg", "0004.jpg", "0005.jpg", "0006.jpg")


@pytest.fixture(scope="module")
def photos(data_root, tmp_path_factory):
    src = data_root / "mvs" / "strecha_fountain_P11" / "images"
    if not src.is_dir():
        pytest.skip(f"fountain-P11 not found at {src}")
    folder = tmp_path_factory.mktemp("photos")
    for n in NAMES:
        shutil.copy(src / n, folder / n)
    return folder


@pytest.fixture(scope="module")
def model(photos, tmp_path_factory):
    pytest.importorskip("pycolmap")
    out = tmp_path_factory.mktemp("sfm") / "out"
    res = CliRunner().invoke(app, ["sfm", str(photos), "-o", str(out), "--max-image-size", "800", "--threads", "2"])
    assert res.exit_code == 0, res.output
    return out, res.output


def test_sfm_recovers_the_exact_camera_centres(model, data_root):
    from stereodepth.mvs import read_scene

    out, text = model
    assert "registered 4/4 images" in text and "mean reprojection error" in text and "mean track length" in text
    scene = read_scene(out)  # our reader, through out/sparse and the out/images link
    exact = read_scene(data_root / "mvs" / "strecha_fountain_P11")
    assert [v.name for v in scene.views] == list(NAMES)
    got = np.array([v.center for v in scene.views])
    want = np.array([exact.views[exact.index(n)].center for n in NAMES])
    res, extent = centre_residual(got, want)
    assert res.max() < 0.003 * extent, (res, extent)  # 3 mm-level over a few metres
    # two cameras swapped (a wrong registration) is far off
    assert centre_residual(got[[1, 0, 2, 3]], want)[0].max() > 0.03 * extent
    assert scene.views[0].camera.dist[0] != 0  # SIMPLE_RADIAL: k is kept for the undistortion
    assert len(scene.points) > 1000
    top = cv2.imread(str(out / "sfm_top_view.png"))
    assert top is not None and top.shape == (800, 800, 3) and (top < 250).any()
    assert (out / "database.db").is_file() and (out / "sfm_summary.json").is_file()


def test_sfm_model_reads_in_colmap(model):
    pycolmap = pytest.importorskip("pycolmap")
    out, _ = model
    rec = pycolmap.Reconstruction(str(out / "sparse"))
    assert rec.num_reg_images() == 4 and {p.name for p in (out / "sparse").iterdir()} >= {
        "cameras.bin", "images.bin", "points3D.bin"}


def _write(folder, name, image):
    folder.mkdir(exist_ok=True)
    cv2.imwrite(str(folder / name), image)


def _noise(seed, size=(160, 120)):
    return (np.random.default_rng(seed).random((size[1], size[0])) * 255).astype(np.uint8)


@pytest.mark.parametrize("case,args,message", [
    ("one", [], "at least 2 images"),
    ("corrupt", [], "corrupt or not in a supported image format"),
    ("mixed", [], "--camera-mode single needs images of one size"),
    ("ok", ["--matcher", "vocabtree"], "needs a vocabulary tree file"),
    ("ok", ["--matcher", "magic"], "unknown --matcher"),
    ("ok", ["--camera-mode", "shared"], "unknown --camera-mode"),
    ("ok", ["--mapper", "hybrid"], "unknown --mapper"),
    ("ok", ["--max-image-size", "0"], "--max-image-size"),
    ("missing", [], "does not exist"),
])
def test_sfm_bad_input(tmp_path, case, args, message):
    folder = tmp_path / "images"
    if case == "one":
        _write(folder, "a.png", _noise(0))
    elif case == "corrupt":
        _write(folder, "a.png", _noise(0))
        (folder / "b.jpg").write_bytes(b"\xff\xd8 not really a jpeg")
    elif case == "mixed":
        _write(folder, "a.png", _noise(0))
        _write(folder, "b.png", _noise(1, (100, 80)))
    elif case == "ok":
        _write(folder, "a.png", _noise(0))
        _write(folder, "b.png", _noise(1))
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["sfm", str(folder), "-o", str(out), *args])
    assert res.exit_code == 2 and message in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == (["images"] if case != "missing"
                                                                                else [])


def test_sfm_refuses_images_that_share_no_features(tmp_path):
    import subprocess
    import sys

    pytest.importorskip("pycolmap")
    folder = tmp_path / "images"
    for k in range(3):
        _write(folder, f"{k}.png", cv2.GaussianBlur(_noise(k, (320, 240)), (0, 0), 1.5))
    out = tmp_path / "out"
    # a real process: COLMAP logs on the C++ stderr, which must stay quiet but for the one line
    res = subprocess.run([sys.executable, "-m", "stereodepth", "sfm", str(folder), "-o", str(out), "--threads", "1"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr[-2000:]
    assert "could be registered" in res.stderr and "not registered: 0.png, 1.png, 2.png" in res.stderr
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["images"]


def _synthetic_model(rigs: int, frames: int):
    """pycolmap's synthetic scene: ``rigs`` cameras of ``frames`` images each, the principal point at (530, 370)
    (off the 1024x768 image's centre by 18, 14 px), 2D points with 0.5 px noise; returned with the principal
    point reset to the centre, where COLMAP's mapper holds it."""
    pycolmap = pytest.importorskip("pycolmap")
    pycolmap.set_random_seed(0)
    options = pycolmap.SyntheticDatasetOptions()
    options.num_rigs, options.num_cameras_per_rig, options.num_frames_per_rig = rigs, 1, frames
    options.num_points3D = 400
    options.camera_params = [1280.0, 530.0, 370.0, 0.0]
    rec = pycolmap.synthesize_dataset(options)
    noise = pycolmap.SyntheticNoiseOptions()
    noise.point2D_stddev = 0.5
    pycolmap.synthesize_noise(noise, rec)
    for cid in list(rec.cameras):
        camera = rec.cameras[cid]
        params = camera.params.copy()
        params[1], params[2] = 512.0, 384.0
        camera.params = params
        rec.cameras[cid] = camera
    return pycolmap, rec


def test_the_last_bundle_adjustment_finds_the_principal_point():
    from stereodepth.sfm.run import refine_principal_points

    pycolmap, rec = _synthetic_model(1, 10)
    level, pycolmap.logging.minloglevel = pycolmap.logging.minloglevel, 3
    try:
        held = pycolmap.Reconstruction(rec)
        pycolmap.bundle_adjustment(held)  # COLMAP's own: the principal point stays at the centre
        assert refine_principal_points(pycolmap, rec)
    finally:
        pycolmap.logging.minloglevel = level
    assert np.allclose(held.cameras[1].params[1:3], [512, 384])
    assert np.abs(rec.cameras[1].params[1:3] - [530, 370]).max() < 2.0, rec.cameras[1].params
    assert abs(rec.cameras[1].params[0] - 1280) < 0.005 * 1280


def test_a_camera_of_fewer_than_three_images_keeps_its_principal_point():
    from stereodepth.sfm.run import refine_principal_points

    pycolmap, rec = _synthetic_model(5, 2)  # five cameras of two images each
    before = {c: rec.cameras[c].params.copy() for c in rec.cameras}
    assert not refine_principal_points(pycolmap, rec)
    assert all(np.array_equal(rec.cameras[c].params, before[c]) for c in rec.cameras)


def test_umeyama_by_hand():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(10, 3))
    a = 0.7
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    y = 2.5 * x @ R.T + [1.0, -2.0, 0.5]
    s, R2, t = umeyama(x, y)
    assert s == pytest.approx(2.5) and np.allclose(R2, R) and np.allclose(t, [1, -2, 0.5])
    res, extent = centre_residual(x, y)
    assert res.max() < 1e-9 and extent > 0
    mirrored = y * [1, 1, -1]  # a reflection is not a similarity: the best rotation leaves a residual
    assert centre_residual(x, mirrored)[0].max() > 0.1
    with pytest.raises(InvalidInputError):
        umeyama(x[:2], y[:2])


def test_matcher_rule(tmp_path):
    few = Photos(tmp_path, tuple(f"{k}.jpg" for k in range(20)), ((10, 10),) * 20)
    frames = Photos(tmp_path, tuple(f"frame_{k:05d}.jpg" for k in range(300)), ((10, 10),) * 300)
    mixed = Photos(tmp_path, tuple(f"IMG_{k}.jpg" for k in range(150)) + tuple(f"DSC{k}.jpg" for k in range(50)),
                   ((10, 10),) * 200)
    assert choose_matcher("auto", few, None) == "exhaustive"
    assert choose_matcher("auto", frames, None) == "sequential" and looks_sequential(frames.names)
    assert choose_matcher("auto", mixed, None) == "exhaustive" and not looks_sequential(mixed.names)
    tree = tmp_path / "tree.bin"
    tree.write_bytes(b"x")
    assert choose_matcher("auto", mixed, tree) == "vocabtree"
    with pytest.raises(InvalidInputError, match="does not exist"):
        choose_matcher("vocabtree", few, tmp_path / "none.bin")


def test_focal_prior_from_exif_else_image_size(tmp_path):
    pycolmap = pytest.importorskip("pycolmap")
    Image = pytest.importorskip("PIL.Image")
    from stereodepth.sfm.inputs import list_photos
    from stereodepth.sfm.run import SfMOptions, _extract

    folder = tmp_path / "images"
    folder.mkdir()
    for k, focal in enumerate((35.0, None)):
        im = Image.fromarray(np.dstack([cv2.GaussianBlur(_noise(k, (320, 240)), (0, 0), 1)] * 3))
        exif = Image.Exif()
        if focal:
            exif[0x010F], exif[0x0110] = "Canon", "Canon EOS 5D"
            exif.get_ifd(0x8769)[37386] = focal
            exif.get_ifd(0x8769)[41989] = 50  # focal length in 35 mm film
        im.save(folder / f"{k}.jpg", exif=exif.tobytes())
    photos = list_photos(folder)
    focal = _extract(pycolmap, tmp_path / "db.db", photos, SfMOptions(camera_mode="per-image", threads=1))
    assert focal["exif"] == 1 and focal["image size"] == 1 and focal["gps"] == 0
