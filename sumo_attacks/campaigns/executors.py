"""Where a sweep's runs execute: a local process pool (default) or a Dask distributed cluster.

libsumo holds one simulation per process, so every run is one task in a worker process
(never a thread), workers are started with 'forkserver' (or 'spawn'), never forked from a
process that may hold a simulation. Each executor yields one results row per run as runs
finish, in completion order; a failing run yields a failed row and the others go on.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import threading
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Iterator, Sequence

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.campaigns.results import RunTask, execute_run, row_from_run_dir, write_failed_run

log = logging.getLogger(__name__)

EXECUTORS = ("local", "dask")
RunFn = Callable[[RunTask], dict]


def mp_context():
    """'forkserver' where the platform has it (Linux), else 'spawn': no fork of a SUMO process."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


PARENT_POLL_S = 1.0


def _exit_with_parent(parent_pid: int) -> None:
    """Worker initializer: end this worker when the sweep process is gone (killed with SIGKILL).

    ProcessPoolExecutor's workers would otherwise wait on their task queue for ever.
    """

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            try:
                os.kill(parent_pid, 0)
            except ProcessLookupError:
                os._exit(3)
            except PermissionError:  # the pid now belongs to another user's process: ours is gone
                os._exit(3)

    threading.Thread(target=watch, name="sumo-attacks-parent-watch", daemon=True).start()


def _failed(task: RunTask, error: str) -> dict:
    """Record a run the worker could not report on itself (its process died, or the task broke)."""
    folder = write_failed_run(task, error)
    return row_from_run_dir(folder)


class LocalExecutor:
    """A pool of `workers` processes; at most one run per worker at a time."""

    name = "local"

    def __init__(self, workers: int, run_fn: RunFn = execute_run):
        if workers < 1:
            raise ConfigError("--workers", str(workers), "expected a whole number >= 1")
        self.workers = workers
        self.run_fn = run_fn

    def __enter__(self) -> "LocalExecutor":
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def map_unordered(self, tasks: Sequence[RunTask]) -> Iterator[dict]:
        pending = deque(tasks)
        # runs in flight when a worker process died: which one killed it is unknown, so each is
        # run again alone; one that kills its worker alone is recorded as failed
        suspects: deque[RunTask] = deque()
        ctx = mp_context()
        while pending or suspects:
            solo = bool(suspects)
            queue = suspects if solo else pending
            limit = 1 if solo else self.workers
            pool = ProcessPoolExecutor(
                max_workers=min(limit, len(queue)), mp_context=ctx,
                initializer=_exit_with_parent, initargs=(os.getpid(),),
            )
            in_flight: dict = {}
            victims: list[RunTask] = []
            try:
                while (queue or in_flight) and not victims:
                    while queue and len(in_flight) < limit:
                        task = queue.popleft()
                        in_flight[pool.submit(self.run_fn, task)] = task
                    done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                    for future in done:
                        task = in_flight.pop(future)
                        try:
                            yield future.result()
                        except BrokenProcessPool:
                            victims.append(task)
                        except Exception as exc:  # noqa: BLE001 - the task function itself broke
                            yield _failed(task, f"{type(exc).__name__}: {exc}")
                victims.extend(in_flight.values())  # a dead worker breaks the pool: all in flight are lost
            finally:
                pool.shutdown(wait=True, cancel_futures=True)
            if solo:
                for task in victims:
                    log.warning("run %s failed: its worker process died while running it alone", task.run_id)
                    yield _failed(task, "WorkerDied: the worker process died while running it (SUMO crashed?)")
            else:
                suspects.extend(victims)


class DaskExecutor:
    """Runs on a Dask distributed cluster: an existing one (`scheduler`) or a LocalCluster.

    The cluster's workers must see `--out` at the same path (one machine, or a shared
    filesystem). A LocalCluster has `workers` single-threaded worker processes.
    """

    name = "dask"

    def __init__(self, workers: int, scheduler: str | None = None, run_fn: RunFn = execute_run):
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ConfigError("--executor", "dask", "needs the dask distributed package: pip install 'dask[distributed]'") from None
        if workers < 1:
            raise ConfigError("--workers", str(workers), "expected a whole number >= 1")
        self.workers = workers
        self.scheduler = scheduler
        self.run_fn = run_fn
        self._cluster = None
        self._client = None
        self._logger_level = logging.NOTSET

    def __enter__(self) -> "DaskExecutor":
        from distributed import Client, LocalCluster

        # distributed logs every worker start and stop at INFO; keep the terminal for the progress
        # bar unless the root logger asks for more (--debug)
        quiet = logging.getLogger().getEffectiveLevel() > logging.INFO
        self._logger_level = logging.getLogger("distributed").level
        if quiet:
            logging.getLogger("distributed").setLevel(logging.WARNING)

        if self.scheduler:
            try:
                self._client = Client(self.scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise ConfigError("--scheduler", self.scheduler, f"cannot reach the Dask scheduler ({exc})") from None
        else:
            self._cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,  # libsumo: one simulation per process at a time
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self._client = Client(self._cluster)
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if self._client is not None:
                self._client.close()
            if self._cluster is not None:
                self._cluster.close()
        finally:
            self._client = self._cluster = None
            logging.getLogger("distributed").setLevel(self._logger_level)

    def map_unordered(self, tasks: Sequence[RunTask]) -> Iterator[dict]:
        from distributed import as_completed

        if self._client is None:
            raise RuntimeError("use DaskExecutor as a context manager")
        by_key = {}
        futures = []
        for task in tasks:
            # key = run id: the scheduler never runs the same run twice at once
            future = self._client.submit(self.run_fn, task, key=f"sumo-attacks-{task.run_id}", pure=False)
            by_key[future.key] = task
            futures.append(future)
        try:
            for future in as_completed(futures):
                task = by_key[future.key]
                try:
                    yield future.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker, a lost worker, ...
                    yield _failed(task, f"{type(exc).__name__}: {exc}")
                future.release()
        finally:
            for future in futures:
                if not future.done():
                    future.cancel()


def make_executor(kind: str, workers: int, scheduler: str | None = None, run_fn: RunFn = execute_run):
    if kind not in EXECUTORS:
        raise ConfigError("--executor", kind, f"expected one of {', '.join(EXECUTORS)}")
    if scheduler and kind != "dask":
        raise ConfigError("--scheduler", scheduler, "needs --executor dask")
    if kind == "dask":
        return DaskExecutor(workers, scheduler, run_fn)
    return LocalExecutor(workers, run_fn)
