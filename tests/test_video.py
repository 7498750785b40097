"""stereodepth video / batch.video.match_video on small synthetic videos made with OpenCV."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from stereodepth.batch.video import match_video
from stereodepth.cli.app import app
from stereodepth.errors import FileFormatError, InvalidInputError
from stereodepth.io import read_disparity as read_pfm  # NaN for invalid (PFM stores inf)
from stereodepth.pipeline import Pipeline

W, H, SHIFTS = 96, 64, (3, 6, 9, 5)


def _frames():
    """Right views panning over a random texture; the left view is the right shifted by SHIFTS[i] (d known)."""
    rng = np.random.default_rng(0)
    base = (rng.random((H, W + 40)) * 255).astype(np.uint8)
    base = cv2.GaussianBlur(base, (3, 3), 0.7)
    for i, d in enumerate(SHIFTS):
        right = np.ascontiguousarray(base[:, 4 * i:4 * i + W])
        left = np.roll(right, d, 1)  # L(x) = R(x - d); the wrapped band x < d is the usual left band
        yield cv2.cvtColor(left, cv2.COLOR_GRAY2BGR), cv2.cvtColor(right, cv2.COLOR_GRAY2BGR)


def _write(path, frames, size=(W, H)):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 10, size)
    assert writer.isOpened()
    for f in frames:
        writer.write(f)
    writer.release()
    return path


@pytest.fixture
def videos(tmp_path):
    pairs = list(_frames())
    return (_write(tmp_path / "l.avi", [a for a, _ in pairs]), _write(tmp_path / "r.avi", [b for _, b in pairs]),
            _write(tmp_path / "sbs.avi", [np.hstack(p) for p in pairs], (2 * W, H)), pairs)


def test_frames_in_order_known_disparities_and_pfm_equal_to_match(videos, tmp_path):
    left, right, _, pairs = videos
    info = match_video(left, right, tmp_path / "out", max_disparity=15, pfm=True)
    assert info["frames"] == len(SHIFTS) and info["fps"] > 0
    pipe = Pipeline.preset("default")
    for i, d in enumerate(SHIFTS):
        disp = read_pfm(tmp_path / "out" / "frames" / f"{i:06d}.pfm")
        assert np.nanmedian(disp[:, 20:]) == pytest.approx(d, abs=0.5)  # frame i has its own disparity: order kept
        lf, rf = (cv2.cvtColor(f, cv2.COLOR_BGR2RGB) for f in pairs[i])
        np.testing.assert_array_equal(disp, pipe.run(lf, rf, 15))
    cap = cv2.VideoCapture(str(tmp_path / "out" / "disparity.avi"))
    assert cap.isOpened() and int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == len(SHIFTS)
    assert (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))) == (W, H)
    cap.release()
    assert not list((tmp_path / "out").glob(".*"))


def test_side_by_side_and_dask_chunks_keep_the_order(videos, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    left, right, sbs, _ = videos
    here = match_video(sbs, None, tmp_path / "a", max_disparity=15, sbs=True, pfm=True)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as client:
        there = match_video(left, right, tmp_path / "b", max_disparity=15, pfm=True, client=client, chunk=3)
    assert here["frames"] == there["frames"] == len(SHIFTS)
    for i in range(len(SHIFTS)):
        np.testing.assert_array_equal(read_pfm(tmp_path / "a" / "frames" / f"{i:06d}.pfm"),
                                      read_pfm(tmp_path / "b" / "frames" / f"{i:06d}.pfm"))


def test_bad_videos_are_refused_before_writing(videos, tmp_path):
    left, right, _, pairs = videos
    (tmp_path / "junk.avi").write_bytes(b"not a video at all")
    with pytest.raises(FileFormatError, match="cannot open video"):
        match_video(tmp_path / "junk.avi", right, tmp_path / "o1", max_disparity=15)
    short = _write(tmp_path / "short.avi", [b for _, b in pairs[:2]])
    with pytest.raises(InvalidInputError, match="differ in length"):
        match_video(left, short, tmp_path / "o2", max_disparity=15)
    small = _write(tmp_path / "small.avi", [cv2.resize(b, (W // 2, H // 2)) for _, b in pairs], (W // 2, H // 2))
    with pytest.raises(InvalidInputError, match="differ in size"):
        match_video(left, small, tmp_path / "o3", max_disparity=15)
    with pytest.raises(InvalidInputError, match="match_threads must be >= 1"):
        match_video(left, right, tmp_path / "o3", max_disparity=15, match_threads=0)
    assert not any((tmp_path / f"o{i}").exists() for i in (1, 2, 3))


@pytest.mark.parametrize("case", ["missing", "length", "output-file"])
def test_cli_one_line_exit_2(videos, tmp_path, case):
    left, right, _, pairs = videos
    out = tmp_path / "out"
    if case == "missing":
        right = tmp_path / "nope.avi"
    elif case == "length":
        right = _write(tmp_path / "short.avi", [b for _, b in pairs[:2]])
    else:
        out.write_text("x")
    result = CliRunner().invoke(app, ["video", str(left), str(right), "-o", str(out), "-D", "15"])
    assert result.exit_code == 2, result.output
    assert result.output.strip().startswith("error:") and len(result.output.strip().splitlines()) == 1
    assert (out.read_text() == "x") if case == "output-file" else not out.exists()


def test_cli_prints_fps(videos, tmp_path):
    left, right, _, _ = videos
    result = CliRunner().invoke(app, ["video", str(left), str(right), "-o", str(tmp_path / "out"), "-D", "15"])
    assert result.exit_code == 0, result.output
    assert "fps" in result.output and (tmp_path / "out" / "disparity.avi").is_file()


def test_rig_rectification_maps_are_applied(videos, tmp_path):
    from stereodepth.geometry.camera import Camera
    from stereodepth.geometry.rig import StereoRig, save_rig

    left, _, _, pairs = videos
    # the right camera's principal point sits 3 rows lower: its raw frames are the ideal ones moved down 3 rows,
    # which the rig's rectification maps undo (without them the rows do not correspond)
    low = _write(tmp_path / "low.avi", [np.roll(b, 3, axis=0) for _, b in pairs])
    K = np.array([[80.0, 0, (W - 1) / 2], [0, 80.0, (H - 1) / 2], [0, 0, 1]])
    K_low = K.copy()
    K_low[1, 2] += 3
    rig = StereoRig(Camera(K, size=(W, H)), Camera(K_low, size=(W, H)), np.eye(3), np.array([-0.1, 0.0, 0.0]))
    path = save_rig(rig, tmp_path / "rig.yaml")
    info = match_video(left, low, tmp_path / "out", max_disparity=15, rig=path, pfm=True)
    plain = match_video(left, low, tmp_path / "plain", max_disparity=15, pfm=True)
    assert info["frames"] == plain["frames"] == len(SHIFTS)
    for i, d in enumerate(SHIFTS):
        disp = read_pfm(tmp_path / "out" / "frames" / f"{i:06d}.pfm")[8:-8, 24:-8]
        raw = read_pfm(tmp_path / "plain" / "frames" / f"{i:06d}.pfm")[8:-8, 24:-8]
        assert np.mean(np.abs(disp - d) <= 1) > 0.8
        assert np.mean(np.abs(raw - d) <= 1) < 0.5


def test_rerun_without_pfm_removes_the_old_frames_and_keeps_the_disparities(videos, tmp_path):
    """Issue 23: a rerun without --pfm left the earlier run's frames/ beside a video they no longer match."""
    left, right, _, pairs = videos
    out = tmp_path / "out"
    first = match_video(left, right, out, max_disparity=15, pfm=True)
    assert len(list((out / "frames").glob("*.pfm"))) == len(SHIFTS) and first["first_frame_s"] > 0
    again = match_video(left, right, out, max_disparity=15, match_threads=1)
    assert again["frames"] == len(SHIFTS)
    assert sorted(p.name for p in out.iterdir()) == ["disparity.avi"]  # no frames/, no temporary entries


def test_a_failing_frame_leaves_the_earlier_outputs_untouched(videos, tmp_path):
    left, right, _, _ = videos
    out = tmp_path / "out"
    match_video(left, right, out, max_disparity=15, pfm=True)
    before = {p.name: p.read_bytes() for p in (out / "frames").iterdir()}
    video = (out / "disparity.avi").read_bytes()

    class Broken:
        calls = 0

        def run(self, *args, **kwargs):
            Broken.calls += 1
            if Broken.calls == 3:
                raise InvalidInputError("frame 3 is broken")
            return Pipeline.preset("default").run(*args, **kwargs)

    with pytest.raises(InvalidInputError, match="frame 3 is broken"):
        match_video(left, right, out, max_disparity=15, pipeline=Broken())
    assert {p.name: p.read_bytes() for p in (out / "frames").iterdir()} == before  # a failed rerun keeps them
    assert (out / "disparity.avi").read_bytes() == video
    assert sorted(p.name for p in out.iterdir()) == ["disparity.avi", "frames"]
