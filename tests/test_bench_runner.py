import json

import numpy as np
import pytest

from bench_fixtures import kitti_split, legacy_scene, middlebury2014_scene
from stereodepth.bench import methods as methods_mod
from stereodepth.bench import resolve_all, run
from stereodepth.bench import runner
from stereodepth.bench.runner import record_path
from stereodepth.io import read_pfm


@pytest.fixture
def root(tmp_path):
    r = tmp_path / "data"
    middlebury2014_scene(r / "trainingQ" / "Art", seed=0)
    middlebury2014_scene(r / "trainingQ" / "Bob", seed=1)
    legacy_scene(r / "old" / "tsukuba", scale=16)
    kitti_split(r / "kitti" / "training", 2012, frames=("000000",))
    return r


def test_run_scores_every_scene_and_writes_files(root, tmp_path):
    out = tmp_path / "out"
    ms = resolve_all("opencv-sgbm,opencv-bm")
    result = run([root], ms, out)
    assert result.computed == 8 and result.reused == 0 and len(result.records) == 8
    keys = sorted({r["key"] for r in result.records})
    assert keys == ["kitti2012/000000", "middlebury2001/tsukuba", "middlebury2014/Art", "middlebury2014/Bob"]
    for r in result.records:
        for f in r["files"].values():
            assert (out / f).is_file()
        assert r["time_s"] > 0 and r["kind"] == ("kitti" if r["dataset"] == "kitti2012" else "middlebury")
        assert set(r["regions"]) >= {"all"}
    art = next(r for r in result.records if r["key"] == "middlebury2014/Art" and r["method"] == "opencv-sgbm")
    assert set(art["regions"]) == {"nonocc", "all"} and art["display_range"] == [3.0, 9.0]  # calib vmin/vmax
    disp = read_pfm(out / art["files"]["disparity"])
    assert disp.shape == (art["height"], art["width"])
    # the stored record is the same as the returned one
    assert json.loads(record_path(out, result.scenes[1], ms[0]).read_text())["fingerprint"] == ms[0].fingerprint
    # no temp files left behind
    assert not list(out.rglob(".*.tmp*"))


def test_resume_skips_done_scenes_and_force_recomputes(root, tmp_path):
    out = tmp_path / "out"
    ms = resolve_all("opencv-bm")
    first = run([root], ms, out)
    stamp = {p: p.stat().st_mtime_ns for p in out.rglob("*.json")}
    again = run([root], ms, out)
    assert again.computed == 0 and again.reused == 4
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.json")} == stamp
    assert [r["regions"] for r in again.records] == [r["regions"] for r in first.records]
    # one record removed -> only that one is recomputed
    target = record_path(out, first.scenes[0], ms[0])
    target.unlink()
    assert run([root], ms, out).computed == 1
    assert run([root], ms, out, force=True).computed == 4
    # a second method only runs that method
    assert run([root], resolve_all("opencv-bm,opencv-sgbm"), out).computed == 4


def test_failure_leaves_no_record(root, tmp_path, monkeypatch):
    out = tmp_path / "out"
    calls = []

    def flaky(left, right, dmin, dmax):
        calls.append(left.shape)
        if len(calls) == 4:  # warm-up, kitti2012/000000, middlebury2001/tsukuba, then middlebury2014/Art fails
            raise RuntimeError("boom")
        return methods_mod.opencv_bm(left, right, dmin, dmax)

    monkeypatch.setitem(methods_mod.PEERS, "opencv-bm", flaky)
    monkeypatch.setattr(runner, "_WARM", set())
    ms = resolve_all("opencv-bm")
    with pytest.raises(RuntimeError, match="boom"):
        run([root], ms, out)
    records = list(out.rglob("*.json"))
    assert len(records) == 2  # the scenes done before the failure, each complete
    assert not list(out.rglob(".*.tmp*"))
    monkeypatch.undo()
    assert run([root], ms, out).computed == 2  # resumes with the rest


def test_workers_give_the_same_scores(root, tmp_path):
    ms = resolve_all("opencv-sgbm")
    one = run([root], ms, tmp_path / "a")
    two = run([root], ms, tmp_path / "b", workers=2)
    assert [(r["key"], r["regions"]) for r in one.records] == [(r["key"], r["regions"]) for r in two.records]
    np.testing.assert_array_equal(read_pfm(tmp_path / "a" / one.records[0]["files"]["disparity"]),
                                  read_pfm(tmp_path / "b" / two.records[0]["files"]["disparity"]))


def test_dataset_filter_and_bad_workers(root, tmp_path):
    from stereodepth.errors import FileFormatError
    result = run([root], resolve_all("opencv-bm"), tmp_path / "o", datasets={"kitti2012"})
    assert [r["key"] for r in result.records] == ["kitti2012/000000"]
    with pytest.raises(FileFormatError, match="no scene of dataset"):
        run([root], resolve_all("opencv-bm"), tmp_path / "o", datasets={"eth3d"})
    with pytest.raises(FileFormatError, match="workers"):
        run([root], resolve_all("opencv-bm"), tmp_path / "o", workers=0)


def test_a_method_that_fails_while_writing_leaves_none_of_its_files(root, tmp_path, monkeypatch):
    """issue 23: a scene's files appear with its record or not at all (here the paper figure, written after the
    map and the thumbnails, fails for the first Middlebury 2014 scene)."""
    from stereodepth.errors import FileFormatError

    real = runner.write_scene_figure

    def fails_on_art(path, sample, *args):
        if sample.name == "Art":
            raise FileFormatError("disk full")
        return real(path, sample, *args)

    monkeypatch.setattr(runner, "write_scene_figure", fails_on_art)
    out = tmp_path / "out"
    with pytest.raises(FileFormatError, match="disk full"):
        run([root], resolve_all("opencv-bm"), out)
    assert not (out / "scenes" / "middlebury2014" / "Art").exists()  # no map, thumbnail or empty folder
    done = sorted(p.parent.name for p in out.rglob("*.json"))
    assert done == ["000000", "tsukuba"]  # the scenes before it, complete
    for record in out.rglob("*.json"):
        for f in json.loads(record.read_text())["files"].values():
            assert (out / f).is_file()
    assert not [p for p in out.rglob(".*")]
