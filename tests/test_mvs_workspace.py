"""The MVS workspace: per-view maps written as each view finishes, a resumed run bit-identical to an uninterrupted
one that recomputes only the unfinished views, a changed option recomputing, the LRU cache under its budget, and
outputs identical to main's before the workspace (hashes recorded from main at 9de452b on the same scene)."""

import hashlib
import json

import numpy as np
import pytest

from mvs_scenes import as_scene, planes_scene
from stereodepth.mvs import patchmatch
from stereodepth.mvs.cache import LazyMaps, LRUCache
from stereodepth.mvs.run import compute, write_outputs

OPTS = dict(iterations=2, radius=2, step=1)  # fast; the algorithm's accuracy is tested in test_mvs_patchmatch


def _hash(arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


@pytest.fixture(scope="module")
def scene():
    return as_scene(planes_scene(n_views=4, size=(80, 60)))


@pytest.mark.parametrize("method,kw,depth,normal,cloud,n", [
    # re-pinned for issue 25's checker window and 2 trials (main before it: 78d061917a57d8c2, cc9b40fa832d2763,
    # 8859aa38df62cf29, 3049 points)
    ("patchmatch", {}, "0b8b6805569e45e9", "484f772d32a4ac9d", "da8ce164e1ca52e9", 2764),
    ("planesweep", {"n_depths": 64}, "8d8fa016d5be1642", "aabd4b724ae259b1", "9ea15ca65460037e", 3644),
])
def test_outputs_identical_to_main(scene, tmp_path, method, kw, depth, normal, cloud, n):
    res = compute(scene, method, 3, None, 3, out=tmp_path / "out", **kw)
    assert _hash([res.depths[i] for i in range(4)]) == depth
    assert _hash([res.normals[i] for i in range(4)]) == normal
    c = res.cloud
    assert len(c) == n and _hash([c.points, c.normals, c.colors, c.support]) == cloud
    # the same in memory, without a workspace, and from the files
    mem = compute(scene, method, 3, None, 3, **kw)
    assert _hash([mem.depths[i] for i in range(4)]) == depth
    from stereodepth.io.pfm import read_pfm
    assert _hash([read_pfm(tmp_path / "out" / "depth" / f"{v.stem}.pfm") for v in scene.views]) == depth


def _counting(monkeypatch, fail_at=None):
    """Count patchmatch_view calls; raise at call number ``fail_at`` (1-based) as a crash would."""
    calls = []
    real = patchmatch.patchmatch_view

    def view(*args, **kwargs):
        calls.append(args[1])
        if fail_at is not None and len(calls) == fail_at:
            raise RuntimeError("crash in the dense stage")
        return real(*args, **kwargs)

    monkeypatch.setattr(patchmatch, "patchmatch_view", view)
    return calls


def _files(out):
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and ".work" not in p.parts}


def test_resume_after_a_crash_is_bit_identical_and_skips_finished_views(scene, tmp_path, monkeypatch):
    whole = tmp_path / "whole"
    write_outputs(scene, compute(scene, "patchmatch", 3, None, 3, out=whole, **OPTS), whole)
    # crash in the 6th view computation: 4 photometric views and 1 geometric view are done
    out = tmp_path / "out"
    calls = _counting(monkeypatch, fail_at=6)
    with pytest.raises(RuntimeError):
        compute(scene, "patchmatch", 3, None, 3, out=out, **OPTS)
    assert len(list((out / ".work" / "first").glob("*.npz"))) == 4 and len(list((out / "depth").glob("*.pfm"))) == 1
    assert not [p for p in out.rglob(".*tmp*")]
    monkeypatch.undo()
    calls = _counting(monkeypatch)
    res = compute(scene, "patchmatch", 3, None, 3, out=out, **OPTS)
    assert calls == [1, 2, 3]  # only the unfinished geometric passes
    assert not (out / ".work" / "first").exists()  # dropped once every view is final
    write_outputs(scene, res, out)
    assert _files(out) == _files(whole)  # bit-identical maps, cloud, montage and cameras
    # a third run with the same inputs recomputes nothing
    calls.clear()
    compute(scene, "patchmatch", 3, None, 3, out=out, **OPTS)
    assert calls == []


def test_a_changed_option_recomputes_every_view(scene, tmp_path, monkeypatch):
    out = tmp_path / "out"
    compute(scene, "planesweep", 3, None, 3, out=out, n_depths=32)
    key = json.loads((out / ".work" / "key.json").read_text())
    assert key["method"] == "planesweep" and key["options"]["n_depths"] == 32 and len(key["scene"]) == 4
    before = (out / "depth" / "view01.pfm").read_bytes()
    res = compute(scene, "planesweep", 3, None, 3, out=out, n_depths=48)
    assert res.store.computed == [("final", i) for i in range(4)]
    assert (out / "depth" / "view01.pfm").read_bytes() != before
    again = compute(scene, "planesweep", 3, None, 3, out=out, n_depths=48)
    assert again.store.computed == []


def test_sigterm_during_the_dense_stage_then_rerun(scene_dir, tmp_path):
    """A real kill: SIGTERM the `stereodepth mvs` process once some views are written, rerun, compare."""
    import os
    import signal
    import subprocess
    import sys
    import time

    folder, _ = scene_dir
    env = {**os.environ, "STEREODEPTH_NO_DAEMON": "1"}
    cmd = [sys.executable, "-m", "stereodepth", "mvs", str(folder), "--views", "3"]
    whole, out = tmp_path / "whole", tmp_path / "out"
    subprocess.run(cmd + ["-o", str(whole)], env=env, check=True, capture_output=True)
    proc = subprocess.Popen(cmd + ["-o", str(out)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((out / ".work" / "first").glob("*.npz"))) >= 2:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the run finished before it could be killed (machine too fast for this scene)")
    assert not (out / "fused.ply").exists()
    assert not [p for p in out.rglob("*") if p.is_file() and p.stat().st_size == 0]
    rerun = subprocess.run(cmd + ["-o", str(out)], env=env, capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    assert _files(out) == _files(whole)


def test_lru_cache_evicts_least_recently_used():
    cache = LRUCache(budget=250)
    loads = []

    def load(k):
        loads.append(k)
        return np.zeros(100, np.uint8)

    for k in (1, 2, 1, 3):  # 3 evicts 2 (1 was used more recently)
        cache.get(k, lambda k=k: load(k))
    assert loads == [1, 2, 3] and 1 in cache and 2 not in cache and cache.bytes == 200 and cache.peak <= 250
    big = cache.get(4, lambda: np.zeros(1000, np.uint8))  # over the budget on its own: kept alone
    assert len(cache) == 1 and big.nbytes == 1000
    lazy = LazyMaps(LRUCache(0), "x", [0, 2], lambda i: np.full(3, i))
    assert sorted(lazy) == [0, 2] and lazy[2][0] == 2 and 1 not in lazy
    with pytest.raises(KeyError):
        lazy[1]


def test_a_small_memory_budget_streams_and_gives_the_same_result(scene, tmp_path):
    full = compute(scene, "patchmatch", 3, None, 3, out=tmp_path / "a", **OPTS)
    from stereodepth.mvs.run import cache_budget
    need = 10**9 - cache_budget(scene, "patchmatch", 3, 10**9, **OPTS)  # one view's PatchMatch arrays
    small = compute(scene, "patchmatch", 3, None, 3, out=tmp_path / "b", memory_budget=need + 60_000, **OPTS)
    cache = small.store.cache
    assert cache.budget == 60_000  # less than two views' first-pass maps (2 x 96 kB)
    assert cache.peak <= max(cache.budget, 80 * 60 * 24) and cache.misses > 4 * 3
    a, b = full.cloud, small.cloud
    assert np.array_equal(a.points, b.points) and np.array_equal(a.normals, b.normals)
    assert small.depth_map(1).view is scene.views[1] and small.normal_map(1).normal.shape == (60, 80, 3)


def test_views_on_dask_give_the_local_result(scene, tmp_path):
    pytest.importorskip("dask.distributed")
    local = compute(scene, "patchmatch", 3, None, 3, out=tmp_path / "local", **OPTS)
    write_outputs(scene, local, tmp_path / "local")
    remote = compute(scene, "patchmatch", 3, None, 3, out=tmp_path / "dask", workers=2, **OPTS)
    assert remote.store.computed == []  # every view was computed by a worker, none in this process
    write_outputs(scene, remote, tmp_path / "dask")
    assert _files(tmp_path / "dask") == _files(tmp_path / "local")
    # a local rerun finds every view done
    again = compute(scene, "patchmatch", 3, None, 3, out=tmp_path / "dask", **OPTS)
    assert again.store.computed == [] and _hash([again.depths[i] for i in range(4)]) == _hash(
        [local.depths[i] for i in range(4)])


def test_dask_refusals(scene, tmp_path):
    from stereodepth.errors import InvalidInputError, StereoDepthError
    with pytest.raises(InvalidInputError, match="need an output folder"):
        compute(scene, "patchmatch", 3, None, 3, workers=2)
    with pytest.raises(StereoDepthError, match="cannot reach the Dask scheduler"):
        compute(scene, "planesweep", 3, None, 3, out=tmp_path / "out", scheduler="tcp://127.0.0.1:9")
    assert not (tmp_path / "out").exists()


def test_sparse_points_are_kept_for_a_rerun(tmp_path):
    from dataclasses import replace

    from stereodepth.mvs.workspace import with_cached_sparse_points
    bare = replace(as_scene(planes_scene(n_views=3, size=(40, 30))), depth_range=None)
    calls = []

    def triangulate(s):
        calls.append(1)
        return replace(s, points=np.arange(12.0).reshape(4, 3))

    a = with_cached_sparse_points(bare, tmp_path, triangulate)
    b = with_cached_sparse_points(bare, tmp_path, triangulate)
    assert len(calls) == 1 and np.array_equal(a.points, b.points)
    other = bare.scaled(0.5)  # other cameras: matched again
    with_cached_sparse_points(other, tmp_path, triangulate)
    assert len(calls) == 2
