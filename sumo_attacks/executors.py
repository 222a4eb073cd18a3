"""Where a sweep's runs execute: a local process pool (default) or a Dask distributed cluster.

libsumo holds one simulation per process, so every run is one task in a worker process
(never a thread), workers are started with 'forkserver' (or 'spawn'), never forked from a
process that may hold a simulation. Each executor yields one results row per run as runs
finish, in completion order; a failing run yields a failed row and the others go on.
"""

from __future__ import annotations

import logging
import multiprocessing
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Iterator, Sequence

from sumo_attacks.errors import ConfigError
from sumo_attacks.results import RunTask, execute_run, row_from_run_dir, write_failed_run

log = logging.getLogger(__name__)

EXECUTORS = ("local", "dask")
MAX_ATTEMPTS = 2  # a run in flight when its worker process died is retried once, then failed
RunFn = Callable[[RunTask], dict]


def mp_context():
    """'forkserver' where the platform has it (Linux), else 'spawn': no fork of a SUMO process."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def _died(task: RunTask, detail: str) -> dict:
    folder = write_failed_run(task, f"WorkerDied: {detail}")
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
        attempts: dict[str, int] = {}
        ctx = mp_context()
        while pending:
            pool = ProcessPoolExecutor(max_workers=min(self.workers, len(pending)), mp_context=ctx)
            in_flight: dict = {}
            victims: list[RunTask] = []
            try:
                while (pending or in_flight) and not victims:
                    while pending and len(in_flight) < self.workers:
                        task = pending.popleft()
                        in_flight[pool.submit(self.run_fn, task)] = task
                    done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                    for future in done:
                        task = in_flight.pop(future)
                        try:
                            yield future.result()
                        except BrokenProcessPool:
                            victims.append(task)
                        except Exception as exc:  # noqa: BLE001 - the task function itself broke
                            yield _died(task, f"{type(exc).__name__}: {exc}")
                # a dead worker breaks the whole pool: every run in flight is lost with it
                victims.extend(in_flight.values())
            finally:
                pool.shutdown(wait=True, cancel_futures=True)
            for task in reversed(victims):
                attempts[task.run_id] = attempts.get(task.run_id, 0) + 1
                if attempts[task.run_id] >= MAX_ATTEMPTS:
                    log.warning("run %s failed: a worker process died while running it, twice", task.run_id)
                    yield _died(task, "a worker process died while running it (SUMO crashed?), twice")
                else:
                    pending.appendleft(task)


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

    def __enter__(self) -> "DaskExecutor":
        from distributed import Client, LocalCluster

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
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()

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
                    yield _died(task, f"{type(exc).__name__}: {exc}")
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
