"""`batch` when its workers die where the nannies cannot help (found by benchmarks/soak.py): a worker lost while the
local cluster starts, a cluster whose nannies were all dropped, a scheduler with no worker left."""

from __future__ import annotations

import threading

import cv2
import pytest
from typer.testing import CliRunner

import scenes

pytest.importorskip("dask.distributed")

from stereodepth.batch import cluster as batch_cluster  # noqa: E402
from stereodepth.batch import read_manifest, run  # noqa: E402
from stereodepth.cli.app import app  # noqa: E402
from dask.distributed import LocalCluster  # noqa: E402 - the real one, before a test replaces it


def _pairs(tmp_path, n=3):
    folder = tmp_path / "in"
    for side in ("left", "right"):
        (folder / side).mkdir(parents=True)
    for i in range(n):
        s = scenes.fronto_parallel(d=3, height=24, width=40, seed=i)
        cv2.imwrite(str(folder / "left" / f"p{i}.png"), s.left)
        cv2.imwrite(str(folder / "right" / f"p{i}.png"), s.right)
    return folder


def _threads_cluster(**kwargs):
    """What LocalCluster is asked for, in this process (threads, not processes: seconds less per test)."""
    return LocalCluster(n_workers=kwargs["n_workers"], threads_per_worker=kwargs["threads_per_worker"],
                        processes=False, dashboard_address=None)


def test_a_worker_lost_while_the_cluster_starts_does_not_lose_the_run(tmp_path, monkeypatch):
    import dask.distributed

    starts = []

    def flaky(**kwargs):
        starts.append(kwargs)
        if len(starts) == 1:
            raise RuntimeError("Nanny failed to start.")  # what distributed raises for a worker killed at start
        return _threads_cluster(**kwargs)

    monkeypatch.setattr(dask.distributed, "LocalCluster", flaky)
    records = run([_pairs(tmp_path)], tmp_path / "out", max_disparity=8, workers=1)
    assert len(starts) == 2
    assert [r["status"] for r in records] == ["done"] * 3
    assert sorted(p.name for p in (tmp_path / "out").glob("*.pfm")) == ["p0.pfm", "p1.pfm", "p2.pfm"]


def test_a_cluster_that_never_starts_is_one_line_exit_2_and_nothing_written(tmp_path, monkeypatch):
    import dask.distributed

    starts = []

    def dead(**kwargs):
        starts.append(kwargs)
        raise RuntimeError("Nanny failed to start.")

    monkeypatch.setattr(dask.distributed, "LocalCluster", dead)
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["batch", str(_pairs(tmp_path)), "-o", str(out), "-D", "8", "--workers", "2"])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "did not start its 2 worker(s) in 3 tries" in lines[0], result.output
    assert "Traceback" not in result.output and "RuntimeError: Nanny" in lines[0]
    assert len(starts) == batch_cluster.CLUSTER_START_TRIES
    assert not out.exists()


def test_a_scheduler_without_workers_gives_failed_records_instead_of_waiting_forever(tmp_path, monkeypatch):
    from dask.distributed import Client

    monkeypatch.setattr(batch_cluster, "NO_WORKER_TIMEOUT_S", 1.0)
    cluster = LocalCluster(n_workers=0, processes=False, dashboard_address=None)
    client = Client(cluster)
    box = {}
    try:
        worker = threading.Thread(target=lambda: box.update(records=run([_pairs(tmp_path)], tmp_path / "out",
                                                                        max_disparity=8, client=client)),
                                  daemon=True)
        worker.start()
        worker.join(timeout=60)
        assert not worker.is_alive(), "batch waited forever on a cluster without workers"
    finally:
        client.close()
        cluster.close()
    records = box["records"]
    assert [r["status"] for r in records] == ["failed"] * 3
    assert all("no Dask worker for 1 s" in r["error"] for r in records)
    assert len(read_manifest(tmp_path / "out" / "manifest.jsonl")) == 3  # one record each, a rerun redoes them
    assert not list((tmp_path / "out").glob("*.pfm"))


def test_the_watch_replaces_a_worker_the_cluster_dropped():
    from dask.distributed import Client
    from distributed.core import Status

    cluster = LocalCluster(n_workers=1, processes=False, dashboard_address=None)
    client = Client(cluster)
    try:
        (name, first), = cluster.workers.items()
        cluster.sync(first.close)  # what the cluster's lost-worker timeout does to a nanny whose worker stays away
        assert first.status == Status.closed
        deadline = batch_cluster.time.monotonic() + 30
        while client.nthreads() and batch_cluster.time.monotonic() < deadline:
            batch_cluster.time.sleep(0.05)
        assert not client.nthreads()
        clock = [0.0]
        watch = batch_cluster.Watch(client, cluster, timeout=60, clock=lambda: clock[0])
        watch.check()
        assert watch.restarts == 1
        assert cluster.workers[name] is not first and cluster.workers[name].status == Status.running
        client.wait_for_workers(1, timeout=30)
        assert client.submit(sum, [1, 2]).result(timeout=30) == 3
        clock[0] += 0.5
        watch.check()  # within its period: nothing to do, nothing restarted
        assert watch.restarts == 1
    finally:
        client.close()
        cluster.close()


def test_the_watch_gives_up_only_after_its_timeout_without_any_worker():
    class NoWorkers:
        def nthreads(self):
            return {}

    clock = [0.0]
    watch = batch_cluster.Watch(NoWorkers(), None, timeout=30, clock=lambda: clock[0])
    for t in (0.0, 10.0, 29.0):
        clock[0] = t
        watch.check()
    clock[0] = 30.5
    with pytest.raises(batch_cluster.NoWorkerError, match="no Dask worker for 30 s"):
        watch.check()


def test_a_pair_run_on_a_worker_drops_only_distributeds_cancellation_warnings(tmp_path):
    import logging

    log = logging.getLogger("distributed.worker.state_machine")
    log.filters = [f for f in log.filters if f is not batch_cluster._drop_cancelled_instruction]
    run([_pairs(tmp_path, 1)], tmp_path / "out", max_disparity=8, workers=0)  # process_item, as a worker runs it
    assert batch_cluster._drop_cancelled_instruction in log.filters

    def record(message):
        return logging.LogRecord(log.name, logging.WARNING, "x", 1, message, None, None)

    assert not log.filter(record("Async instruction for <Task cancelled name=\"execute('stereodepth-item-p0')\" "
                                 "coro=<Worker.execute() done>> ended with CancelledError"))
    assert log.filter(record("Compute Failed"))  # everything else still shows
