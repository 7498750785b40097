"""Where batch work runs: a Dask client on a scheduler given, or on a LocalCluster started here, and a watch that
keeps the cluster staffed while the batch waits for its results.

A LocalCluster's nannies restart a worker that dies, but two failures are not theirs to mend (both seen in
``benchmarks/soak.py`` with workers SIGKILLed on a timer):

- a worker lost while the cluster starts fails the whole start (distributed: "Nanny failed to start"), so
  :func:`connect` starts it again, up to :data:`CLUSTER_START_TRIES` times, then raises ClusterStartError;
- a worker killed again while its nanny restarts it stays absent for distributed's ``lost-worker-timeout``, after
  which the cluster closes that nanny for good; once every nanny is gone, nothing computes and the batch would wait
  forever. :class:`Watch` starts a new nanny for each dropped one, and gives up with NoWorkerError when no worker at
  all was there for :data:`NO_WORKER_TIMEOUT_S` (a scheduler given whose workers are all gone, too).
"""

from __future__ import annotations

import logging
import os
import time
from typing import Callable

from ..errors import MissingExtraError, StereoDepthError

#: how many times a LocalCluster is started before giving up
CLUSTER_START_TRIES = 3
#: seconds without any worker after which the batch stops waiting (the items left are recorded failed)
NO_WORKER_TIMEOUT_S = 300.0


class SchedulerError(StereoDepthError, ConnectionError):
    """The Dask scheduler given cannot be reached."""


class ClusterStartError(SchedulerError):
    """The local Dask cluster lost a worker process while starting, on every try."""


class NoWorkerError(SchedulerError):
    """No Dask worker was there to compute for :data:`NO_WORKER_TIMEOUT_S`."""


def _drop_sync_cancel_error(record) -> bool:
    """Logging filter: False for the traceback distributed's ``sync()`` logs when an interrupt (Ctrl-C, or SIGTERM
    turned into one by ``stereodepth batch``) lands before its coroutine has started: its ``cancel`` callback then
    reads an unset variable (NameError in distributed.utils.sync.<locals>.cancel). Nothing is lost; the interrupt
    itself goes on as usual."""
    exc = record.exc_info[1] if record.exc_info else None
    return not (isinstance(exc, NameError) and "cancel" in record.getMessage() and "sync" in record.getMessage())


def _drop_cancelled_instruction(record) -> bool:
    """Logging filter: False for a worker's "Async instruction for <Task cancelled ...> ended with CancelledError",
    which distributed logs for each pair still running when the batch is interrupted (Ctrl-C, SIGTERM): the
    interrupt itself is the news."""
    return "ended with CancelledError" not in record.getMessage()


def quiet_worker() -> None:
    """In a worker process (from the first item it runs): drop distributed's cancellation warnings."""
    log = logging.getLogger("distributed.worker.state_machine")
    if _drop_cancelled_instruction not in log.filters:
        log.addFilter(_drop_cancelled_instruction)


def connect(scheduler: str | None, workers: int | None, threads_per_worker: int):
    """(client, cluster): a client of the scheduler at ``scheduler`` (cluster None), or of a new LocalCluster of
    ``workers`` processes (default: cores / threads) x ``threads_per_worker`` threads."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise MissingExtraError('batch runs need dask.distributed: pip install "stereodepth[dask]"') from None
    tornado_log = logging.getLogger("tornado.application")
    if _drop_sync_cancel_error not in tornado_log.filters:
        tornado_log.addFilter(_drop_sync_cancel_error)
    if scheduler is not None:
        try:
            return Client(scheduler, timeout="5s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerError(f"cannot reach the Dask scheduler at {scheduler} ({type(exc).__name__}); start "
                                 f"one with `dask scheduler` or drop --scheduler to use a local cluster") from None
    n = workers if workers is not None else max(1, (os.cpu_count() or 1) // max(1, threads_per_worker))
    cluster = local_cluster(LocalCluster, n, threads_per_worker)
    try:
        return Client(cluster), cluster
    except BaseException:
        cluster.close()
        raise


def local_cluster(factory, n: int, threads_per_worker: int):
    """``factory(n_workers=n, ...)`` (a LocalCluster), started up to CLUSTER_START_TRIES times: a failed start has
    closed what it started (distributed does), so a new one begins clean; after the last, ClusterStartError."""
    error: BaseException | None = None
    for _ in range(CLUSTER_START_TRIES):
        try:
            return factory(n_workers=n, threads_per_worker=threads_per_worker, processes=True,
                           dashboard_address=None, env={"NUMBA_NUM_THREADS": str(threads_per_worker),
                                                        "OMP_NUM_THREADS": "1"})
        except (RuntimeError, OSError, TimeoutError) as exc:  # "Nanny failed to start", a start timeout
            error = exc
    raise ClusterStartError(f"the local Dask cluster did not start its {n} worker(s) in {CLUSTER_START_TRIES} "
                            f"tries ({type(error).__name__}: {error}); check memory and processes, or give "
                            "--workers 0 to run in this process") from None


class Watch:
    """Called while the batch waits (:meth:`check`, at most once per ``period`` s): on the batch's own cluster,
    starts a new nanny for each one the cluster dropped (at most every ``restart_every`` s); raises NoWorkerError
    once the scheduler had no worker for ``timeout`` s (default :data:`NO_WORKER_TIMEOUT_S`)."""

    def __init__(self, client, cluster=None, timeout: float | None = None, period: float = 1.0,
                 restart_every: float = 10.0, clock: Callable[[], float] = time.monotonic):
        self.client, self.cluster = client, cluster
        self.timeout = NO_WORKER_TIMEOUT_S if timeout is None else timeout
        self.period, self.restart_every, self.clock = period, restart_every, clock
        self._checked = self._restarted = -float("inf")
        self._alone_since: float | None = None
        self.restarts = 0

    def check(self) -> None:
        now = self.clock()
        if now - self._checked < self.period:
            return
        self._checked = now
        if self.cluster is not None:
            self._restart_dropped(now)
        if self.client.nthreads():
            self._alone_since = None
        elif self._alone_since is None:
            self._alone_since = now
        elif now - self._alone_since >= self.timeout:
            raise NoWorkerError(f"no Dask worker for {self.timeout:.0f} s: the workers died and did not come back; "
                                "rerun to compute the items left")

    def _restart_dropped(self, now: float) -> None:
        from distributed.core import Status

        cluster = self.cluster
        for name in [k for k, w in cluster.workers.items() if w.status in (Status.closed, Status.failed)]:
            del cluster.workers[name]  # a nanny whose own start failed: _correct_state opens a new one
        if len(cluster.workers) >= len(cluster.worker_spec) or now - self._restarted < self.restart_every:
            return
        self._restarted = now
        self.restarts += 1
        try:
            cluster.sync(cluster._correct_state)  # waits for the new nannies (scale() would log their failure)
        except Exception:  # noqa: BLE001 - a new worker lost while starting too: the next check tries again
            pass


__all__ = ["ClusterStartError", "NoWorkerError", "SchedulerError", "Watch", "connect", "local_cluster",
           "quiet_worker"]
