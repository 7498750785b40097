"""Batch matching on dask.distributed: every item of the inputs through one pipeline, resumable, with a manifest.

Each item is one task, a pure function of its inputs (:func:`process_item`): it reads the pair, matches it, writes
its outputs atomically (:mod:`stereodepth.io.atomic`) and returns its manifest record, so a retried or duplicated
task (a worker lost mid-task, a rerun) rewrites the same bytes and is harmless. The driver appends each record to
``OUT/manifest.jsonl`` as it arrives (:mod:`.manifest`); a later run skips the items whose record matches the inputs'
checksum and whose outputs still have their recorded sha256, and recomputes the rest.

Where the work runs: ``workers=0`` in this process, one item after the other; by default a ``LocalCluster``
(``workers`` processes x ``threads_per_worker`` threads); ``scheduler="tcp://host:8786"`` an existing cluster
(``dask scheduler`` / ``dask worker``, see docs/scale-out.md); or your own ``client``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from ..errors import InvalidInputError, StereoDepthError
from ..io.checksum import sha256_file
from .cluster import ClusterStartError, NoWorkerError, SchedulerError, Watch, quiet_worker
from .cluster import _drop_sync_cancel_error, connect as _connect  # noqa: F401 - batch.video and mvs use these
from .inputs import Item, checksum, find_items
from .manifest import MANIFEST, append_record, is_done, read_manifest, write_manifest

if TYPE_CHECKING:
    from ..pipeline import Pipeline


class FolderInUseError(StereoDepthError):
    """Another batch run holds the output folder."""


def lock_folder(folder: Path) -> int:
    """Take the exclusive lock of ``folder`` (``flock`` on the folder itself, so no file is left) for this run and
    return its descriptor (close it to release; the system releases it when the process dies). Raises
    FolderInUseError at once when another run holds it: two runs would delete each other's temporary files and
    overwrite each other's manifest records."""
    import fcntl

    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise FolderInUseError(f"output {folder} is in use by another batch run; wait for it to end or give "
                               "another output folder") from None
    return fd


def check_options(max_disparity: int | None, min_disparity: int, method: str, weights: str | None) -> None:
    """What no item can change, refused before any work: a non-integer or empty disparity range, and for a
    network its range, name and weights file (a registry name is fetched here, once, not by every worker)."""
    for flag, value in (("-D / --max-disparity", max_disparity), ("--min-disparity", min_disparity)):
        if value is not None and (isinstance(value, bool) or not float(value).is_integer()):
            raise InvalidInputError(f"{flag} must be an integer, got {value!r}")
    if max_disparity is not None and max_disparity <= min_disparity:
        raise InvalidInputError(f"-D / --max-disparity ({max_disparity}) must be greater than --min-disparity "
                                f"({min_disparity})")
    if method != "pipeline":
        from ..learned.network_method import check_network_range, weights_file

        check_network_range(method, max_disparity, min_disparity)  # an unknown network too
        weights_file(method, weights)


def _final(exc: BaseException) -> bool:
    """Whether a failure would come back on a retry: the package's own errors (bad input, a corrupt file, the
    memory budget, a missing extra) would; a lost worker, an OSError, a runtime error may not."""
    return isinstance(exc, StereoDepthError) and not isinstance(exc, SchedulerError)


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"local:{os.getpid()}"


def _load(item: dict, max_disparity: int | None, min_disparity: int):
    from ..io import read_calib, read_image

    it = Item(**item)
    gt = None
    if it.dataset is not None:
        sample = it.scene_ref().load()
        left, right, gt = sample.left, sample.right, sample.gt
        hi = sample.max_disparity if max_disparity is None else max_disparity
        lo = sample.min_disparity if max_disparity is None else min_disparity
        return left, right, hi, lo, gt, sample.calib
    left, right = read_image(it.left), read_image(it.right)
    cal = read_calib(it.calib) if it.calib else None
    if max_disparity is None:
        if cal is None or cal.ndisp is None:
            raise InvalidInputError(f"{it.name}: no disparity range: pass max_disparity or a calib with ndisp")
        max_disparity = int(cal.ndisp) - 1
    return left, right, max_disparity, min_disparity, gt, cal


def process_item(item: dict, config: str, out_dir: str, digest: str, max_disparity: int | None = None,
                 min_disparity: int = 0, dense: bool = False, memory_budget: int | None = None,
                 viz: bool = False, tiling: bool = True, depth: bool = False, method: str = "pipeline",
                 weights: str | None = None) -> dict:
    """Match one item and write ``OUT/<name>.pfm`` (``<name>.png`` with ``viz``, ``<name>_depth.pfm`` with
    ``depth`` when the item has a calibration) atomically; return its record.

    ``config`` is the pipeline's TOML; ``digest`` the item's input checksum; ``method`` "pipeline" or a network
    (``psmnet``, ``gcnet``, ``raft``: :func:`stereodepth.learned.network_method.match_network` with ``weights``,
    the model loaded once per worker process through :data:`stereodepth.model_cache.MODELS` and shared by its
    threads). An error no retry can change (:func:`_final`: bad input, a corrupt file...) gives a ``"failed"``
    record with ``"final": True``; any other failure raises (the caller retries).
    """
    t0 = time.perf_counter()
    quiet_worker()
    try:
        return _process(item, config, out_dir, digest, max_disparity, min_disparity, dense, memory_budget, viz,
                        tiling, depth, method, weights)
    except Exception as exc:  # noqa: BLE001 - sorted into final (recorded) and retried (raised)
        if not _final(exc):
            raise
        record = _failed(Item(**item), digest, exc, 1, time.perf_counter() - t0)
        record["final"] = True
        return record


def _process(item: dict, config: str, out_dir: str, digest: str, max_disparity: int | None, min_disparity: int,
             dense: bool, memory_budget: int | None, viz: bool, tiling: bool, depth: bool, method: str,
             weights: str | None) -> dict:
    import numpy as np

    from ..io import write_disparity
    from ..pipeline import Pipeline

    t0 = time.perf_counter()
    pipe = Pipeline.from_toml(config)
    left, right, hi, lo, gt, cal = _load(item, max_disparity, min_disparity)
    if method == "pipeline":
        disp = pipe.run(left, right, hi, lo, dense=dense, memory_budget=memory_budget, tiling=tiling)
    else:
        from ..learned.network_method import cached_network, match_network

        disp = match_network(left, right, method, hi, lo, memory_budget=memory_budget,
                             model=cached_network(method, weights))
    out = Path(out_dir)
    name = item["name"]
    outputs = {f"{name}.pfm": write_disparity(out / f"{name}.pfm", disp)}
    if viz:
        from ..viz import write_disparity_png

        outputs[f"{name}.png"] = write_disparity_png(out / f"{name}.png", disp)
    if depth and cal is not None:
        from ..depth import disparity_to_depth
        from ..io import write_pfm

        outputs[f"{name}_depth.pfm"] = write_pfm(out / f"{name}_depth.pfm",
                                                 disparity_to_depth(disp, cal.focal, cal.baseline, cal.doffs))
    record = {"name": name, "inputs": {k: v for k, v in item.items() if k != "name"}, "checksum": digest,
              "status": "done", "time_s": round(time.perf_counter() - t0, 4), "worker": _worker_name(),
              "range": [int(lo), int(hi)], "shape": list(disp.shape),
              "valid": round(float(np.isfinite(disp).mean()), 6),
              "outputs": {k: sha256_file(p) for k, p in outputs.items()}}
    if gt is not None:
        from ..metrics import middlebury_metrics

        m = middlebury_metrics(disp, gt, max_disparity=hi)
        record["metrics"] = {k: round(float(m[k]), 4) for k in ("bad1", "bad2", "avgerr", "coverage")}
    return record


def _failed(item: Item, digest: str, error: BaseException | str, attempts: int, elapsed: float) -> dict:
    text = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
    return {"name": item.name, "inputs": {k: v for k, v in item.to_dict().items() if k != "name"},
            "checksum": digest, "status": "failed", "error": text.strip().splitlines()[-1] if text.strip() else text,
            "attempts": attempts, "time_s": round(elapsed, 4), "worker": None}


def remove_partial_files(out_dir: str | os.PathLike) -> list[Path]:
    """Delete the temporary files atomic writes leave when their process is killed (``.<name>.<random>.tmp*``)."""
    removed = []
    for p in Path(out_dir).glob(".*.tmp*"):
        if p.is_file():
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed


def _pipeline(pipeline: "Pipeline | None", preset: str, config: str | os.PathLike | None) -> "Pipeline":
    from ..pipeline import Pipeline

    if pipeline is not None:
        return pipeline
    return Pipeline.from_toml(config) if config is not None else Pipeline.preset(preset)


def run(inputs: list[str | os.PathLike], output: str | os.PathLike, *, preset: str = "default",
        config: str | os.PathLike | None = None, pipeline: "Pipeline | None" = None,
        max_disparity: int | None = None, min_disparity: int = 0, dense: bool = False,
        memory_budget: int | None = None, tiling: bool = True, viz: bool = False, depth: bool = False,
        method: str = "pipeline", weights: str | None = None,
        workers: int | None = None,
        threads_per_worker: int = 1, scheduler: str | None = None, client=None, retries: int = 2,
        on_record: Callable[[dict, int, int], None] | None = None) -> list[dict]:
    """Match every pair of ``inputs`` into ``output``; return the manifest records, one per item, in input order.

    Parameters:
        inputs: folders (any dataset layout :func:`~stereodepth.datasets.discover.discover` knows, or holding
            ``left/`` + ``right/``) and CSV files of ``left,right[,calib]`` (:mod:`.inputs`).
        output: the output folder (created); it holds ``<name>.pfm`` per item and ``manifest.jsonl``.
        preset, config, pipeline: the pipeline (a preset name, a TOML file, or a Pipeline). Default "default".
        max_disparity, min_disparity: the range (px); default: the dataset's, or the calib's ndisp - 1.
        dense, memory_budget, tiling, viz: as ``stereodepth match`` (``--dense``, ``--memory-budget``,
            ``--tiling/--no-tiling``, ``--viz``); depth: also ``<name>_depth.pfm`` for items with a calibration.
        method, weights: "pipeline" (default) or a network (``psmnet``, ``gcnet``, ``raft``; the learned extra)
            with its weights (a registry name or a file every worker can read).
        workers, threads_per_worker: the LocalCluster's processes (default: cores / threads) and threads
            (default 1); ``workers=0`` runs in this process.
        scheduler: address of an existing Dask scheduler (``tcp://host:8786``); client: your own Client.
        retries: extra tries of an item failing for a reason a retry can change (a lost worker, an OSError;
            default 2) before it is recorded as failed; an item's own bad input is recorded at once. A failed item
            never stops the others. Options no item can change are refused first (:func:`check_options`), and
            a second run on an ``output`` another run holds raises FolderInUseError (:func:`lock_folder`).
        on_record: called with (record, items finished, items to do) as each item finishes (progress bars).
    """
    out = Path(output)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"output {out} is a file, not a folder; give a folder name")
    if retries < 0:
        raise InvalidInputError(f"retries must be >= 0, got {retries}")
    check_options(max_disparity, min_disparity, method, weights)
    items = find_items(list(inputs))
    pipe = _pipeline(pipeline, preset, config)
    toml = pipe.to_toml()
    if max_disparity is None:
        missing = [i.name for i in items if i.dataset is None and i.calib is None]
        if missing:
            raise InvalidInputError(f"no disparity range for {missing[0]} (and {len(missing) - 1} more): pass "
                                    "max_disparity or a calib column with ndisp")
    extra = (f"{toml}\nrange={max_disparity},{min_disparity}\ndense={dense}\nbudget={memory_budget},{tiling}"
             f"\nviz={viz}\ndepth={depth}\nmethod={method},{weights}")
    digests = {i.name: checksum(i, extra) for i in items}
    lock = lock_folder(out) if out.is_dir() else None  # before the manifest is read
    try:
        return _run_locked(items, digests, out, lock, dict(
            config=toml, out_dir=str(out), max_disparity=max_disparity, min_disparity=min_disparity, dense=dense,
            memory_budget=memory_budget, tiling=tiling, viz=viz, depth=depth, method=method, weights=weights),
            workers, threads_per_worker, scheduler, client, retries, on_record)
    finally:
        if lock is not None:
            os.close(lock)


def _run_locked(items: list[Item], digests: dict, out: Path, lock: int | None, args: dict, workers: int | None,
                threads_per_worker: int, scheduler: str | None, client, retries: int,
                on_record: Callable[[dict, int, int], None] | None) -> list[dict]:
    manifest = out / MANIFEST
    records = read_manifest(manifest)
    todo = [i for i in items if not is_done(records.get(i.name), digests[i.name], out)]
    own, cluster = None, None
    if todo and client is None and not (workers == 0 and scheduler is None):
        own, cluster = _connect(scheduler, workers, threads_per_worker)  # before anything is written
        client = own
    try:
        out.mkdir(parents=True, exist_ok=True)
        second = lock_folder(out) if lock is None else None  # the folder is new: lock it now
    except BaseException:
        if own is not None:
            own.close()
        if cluster is not None:
            cluster.close()
        raise
    try:
        return _distribute(items, todo, digests, out, records, args, own, cluster, client, retries, on_record)
    finally:
        if second is not None:
            os.close(second)


def _distribute(items, todo, digests, out, records, args, own, cluster, client, retries, on_record) -> list[dict]:
    manifest = out / MANIFEST
    remove_partial_files(out)

    def finish(record: dict, done: int) -> None:
        records[record["name"]] = record
        append_record(manifest, record)
        if on_record is not None:
            on_record(record, done, len(todo))

    try:
        if todo and client is None:
            for n, item in enumerate(todo, 1):
                t0 = time.perf_counter()
                for attempt in range(1, retries + 2):
                    try:
                        record = process_item(item.to_dict(), digest=digests[item.name], **args)
                        record["attempts"] = attempt
                        break  # done, or a failure no retry changes
                    except Exception as exc:  # noqa: BLE001 - recorded in the manifest, never stops the others
                        record = _failed(item, digests[item.name], exc, attempt, time.perf_counter() - t0)
                finish(record, n)
        elif todo:
            _gather(todo, digests, args, client, cluster, retries, finish)
    finally:
        if own is not None:
            own.close()
        if cluster is not None:
            cluster.close()
        remove_partial_files(out)
        names = {i.name for i in items}
        kept = [r for k, r in records.items() if k not in names] + [records[i.name] for i in items
                                                                     if i.name in records]
        if kept:
            write_manifest(manifest, kept)
    return [records[i.name] for i in items]


def _gather(todo: list[Item], digests: dict, args: dict, client, cluster, retries: int,
            finish: Callable[[dict, int], None]) -> None:
    """Submit every item to ``client`` and ``finish`` each record as it arrives; a :class:`~.cluster.Watch` keeps
    ``cluster`` staffed meanwhile. Without any worker for its timeout, the items still out are cancelled and
    recorded failed (a rerun computes them)."""
    from dask.distributed import as_completed

    futures = {}
    started = time.perf_counter()
    for item in todo:
        key = f"stereodepth-item-{item.name}-{digests[item.name][:16]}"
        futures[client.submit(process_item, item.to_dict(), digest=digests[item.name], key=key,
                              retries=retries, **args)] = item
    watch, pending, n = Watch(client, cluster), as_completed(futures), 0
    try:
        while not pending.is_empty():
            ready = pending.next_batch(block=False)
            if not ready:
                watch.check()
                time.sleep(0.05)
            for future in ready:
                item = futures.pop(future)
                try:
                    record = _result(future, watch)
                    if not record.get("final"):
                        record["attempts"] = None  # Dask retries (and reruns after a lost worker) are not counted
                except NoWorkerError:
                    futures[future] = item
                    raise
                except Exception as exc:  # noqa: BLE001 - the item's own error, recorded; the others go on
                    record = _failed(item, digests[item.name], exc, retries + 1, time.perf_counter() - started)
                n += 1
                finish(record, n)
    except NoWorkerError as exc:
        client.cancel(list(futures))
        for item in futures.values():
            n += 1
            finish(_failed(item, digests[item.name], exc, 1, time.perf_counter() - started), n)


def _result(future, watch: Watch) -> dict:
    """The future's record. A result held by a worker that died since it finished is "lost": result() waits for
    Dask to recompute it (instead of reading the status at the instant as_completed saw it), with the watch
    checked meanwhile."""
    while True:
        try:
            return future.result(timeout=1.0)
        except TimeoutError:
            if future.status == "error":  # the task's own TimeoutError
                raise
            watch.check()


def summary(records: list[dict]) -> str:
    """One line: items done / failed, total and median time, mean bad-2 where scored."""
    done = [r for r in records if r.get("status") == "done"]
    failed = [r for r in records if r.get("status") != "done"]
    times = sorted(r["time_s"] for r in done if r.get("time_s") is not None)
    line = f"{len(done)} done, {len(failed)} failed of {len(records)}"
    if times:
        line += f"; median {times[len(times) // 2]:.2f} s per item"
    scored = [r["metrics"]["bad2"] for r in done if r.get("metrics")]
    if scored:
        line += f"; mean bad-2 {sum(scored) / len(scored):.2f} % over {len(scored)} scored"
    return line


__all__ = ["ClusterStartError", "NoWorkerError", "SchedulerError", "process_item", "remove_partial_files", "run",
           "summary"]
