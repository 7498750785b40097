"""A real Dask cluster (``dask scheduler`` + two ``dask worker`` subprocesses on 127.0.0.1): one worker killed
mid-batch loses nothing and does nothing twice; a SIGTERM to ``stereodepth batch`` leaves no partial file."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dask.distributed")

from stereodepth import match  # noqa: E402
from stereodepth.batch import read_manifest, run  # noqa: E402
from stereodepth.io import read_disparity, read_image, write_image  # noqa: E402

pytestmark = pytest.mark.slow
BIN = Path(sys.executable).parent
MAX_D = 15


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _crops(data_root: Path, folder: Path, n: int) -> Path:
    """n 64x48 crops of the 15 MiddEval3-Q scenes as PNG pairs, listed in a CSV."""
    from stereodepth.datasets.middlebury2014 import iter_scenes

    folder.mkdir(parents=True, exist_ok=True)
    scenes = list(iter_scenes(data_root / "middlebury2014_trainingQ"))
    rows = []
    for i in range(n):
        s = scenes[i % len(scenes)]
        y = 40 + 17 * (i // len(scenes))
        x = 60 + 23 * (i // len(scenes))
        lp, rp = folder / f"c{i:03d}_l.png", folder / f"c{i:03d}_r.png"
        write_image(lp, np.ascontiguousarray(s.left[y:y + 48, x:x + 64]))
        write_image(rp, np.ascontiguousarray(s.right[y:y + 48, x:x + 64]))
        rows.append(f"{lp.name},{rp.name}")
    (folder / "pairs.csv").write_text("\n".join(rows) + "\n")
    return folder / "pairs.csv"


@pytest.fixture
def cluster():
    """A scheduler and two single-threaded workers as subprocesses (own sessions); always torn down."""
    port = _free_port()
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    workers = [subprocess.Popen([str(BIN / "dask"), "worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1",
                                 "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"], env=env,
                                start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
               for _ in range(2)]
    try:
        yield f"tcp://127.0.0.1:{port}", workers
    finally:
        for p in workers + procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)


def _expected(folder: Path, name: str) -> np.ndarray:
    left, right = read_image(folder / f"{name}.png"), read_image(folder / f"{name.replace('_l', '_r')}.png")
    return match(left, right, MAX_D, preset="default")


def test_killed_worker_loses_nothing_and_repeats_nothing(data_root, tmp_path, cluster):
    from dask.distributed import Client

    address, workers = cluster
    csv = _crops(data_root, tmp_path / "in", 100)
    out = tmp_path / "out"
    client = Client(address, timeout="30s")
    try:
        client.wait_for_workers(2, timeout=90)
        # compile the kernels on both workers first: on a cold Numba cache one worker can still be compiling its
        # first pair when the other has finished 25, and would die without a record of its own
        warm = np.ascontiguousarray(read_image(tmp_path / "in" / "c000_l.png"))
        client.run(match, warm, warm, MAX_D)
        seen = []

        def on_record(record, done, total):
            seen.append(record["name"])
            if done == 25:  # midway: one worker dies without a word
                time.sleep(1.0)  # first let both finish items whose results are not fetched yet: they get lost
                os.killpg(workers[0].pid, signal.SIGKILL)

        records = run([csv], out, preset="default", max_disparity=MAX_D, client=client, on_record=on_record)
    finally:
        client.close()
    assert workers[0].poll() is not None
    assert [r["status"] for r in records] == ["done"] * 100
    assert sorted(seen) == sorted(r["name"] for r in records)  # one final record each, none twice
    outputs = sorted(p.name for p in out.iterdir() if p.name != "manifest.jsonl")
    assert outputs == sorted(f"{r['name']}.pfm" for r in records)  # exactly once, no temporary file left
    lines = (out / "manifest.jsonl").read_text().splitlines()
    assert len(lines) == 100 and len(read_manifest(out / "manifest.jsonl")) == 100
    assert len({r["worker"] for r in records}) == 2
    for r in records:
        np.testing.assert_array_equal(read_disparity(out / f"{r['name']}.pfm"), _expected(tmp_path / "in", r["name"]))
    # a second run (in this process) recomputes nothing
    again = []
    run([csv], out, preset="default", max_disparity=MAX_D, workers=0,
        on_record=lambda r, done, total: again.append(r["name"]))
    assert again == []


def test_sigterm_to_batch_leaves_no_partial_file_and_a_rerun_finishes(data_root, tmp_path):
    csv = _crops(data_root, tmp_path / "in", 60)
    out = tmp_path / "out"
    cmd = [str(BIN / "stereodepth"), "batch", str(csv), "-o", str(out), "-D", str(MAX_D), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    manifest = out / "manifest.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if manifest.is_file() and len(manifest.read_text().splitlines()) >= 5:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()[0]
    proc.send_signal(signal.SIGTERM)
    output = proc.communicate(timeout=60)[0]
    assert proc.returncode != 0, output
    assert "Traceback" not in output
    assert not list(out.glob(".*")), "a temporary file was left behind"
    records = read_manifest(manifest)
    assert 5 <= len(records) < 60
    done = {p.stem for p in out.glob("*.pfm")}
    # every recorded item has its file; a file written just before the signal may lack its record (it is redone)
    assert done >= {n for n, r in records.items() if r["status"] == "done"}
    for name in done:  # every file there is whole
        assert read_disparity(out / f"{name}.pfm").shape == (48, 64)
    rerun = subprocess.run(cmd[:-1] + ["0"], capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert f"{len(records)} skipped" in rerun.stdout, rerun.stdout
    final = read_manifest(manifest)
    assert len(final) == 60 and all(r["status"] == "done" for r in final.values())
    assert len(manifest.read_text().splitlines()) == 60
