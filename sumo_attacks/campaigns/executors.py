"""Where a campaign's runs execute: local worker processes (default) or a Dask distributed cluster.

The one process pool of the code base: sweeps, `reproduce` and `beyond` all run here. libsumo
holds one simulation per process, in-process, so every run is one task in a worker process
(never a thread), and workers are started with 'forkserver' (or 'spawn'), never forked from a
process that may hold a simulation. A task is any picklable object with a `run_id`; the
executor calls `run_fn(task)` in a worker and yields its result as runs finish (completion
order). A run that raises, kills its worker twice (it is run once more after the first death:
a worker may also die from outside, such as the OOM killer) or outlives the per-run timeout
yields `fail_fn(task, error)` instead (computed in this process) and the others go on: a hung SUMO is
stopped by killing the worker process that runs it ("timeout after S s"). A worker's log messages
are logged in this process (sumo_attacks/core/process_logs.py), at the levels this process had
when the worker started.
"""

from __future__ import annotations

import gc
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from multiprocessing.connection import wait
from typing import Any, Callable, Iterable, Iterator

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.child_process import adopt_environment, exit_with_parent
from sumo_attacks.core.process_logs import log_here, log_to_parent, logging_levels

log = logging.getLogger(__name__)

EXECUTORS = ("local", "dask")
#: [s] default per-run timeout: a paper run takes seconds, a large sumocfg run minutes
DEFAULT_RUN_TIMEOUT_S = 600.0
#: [s] how long a worker may take to stop after it was told to
STOP_GRACE_S = 5.0
#: modules every worker needs, imported once in the forkserver (an ImportError there is ignored)
PRELOAD = ("sumo_attacks.run.runner", "sumo_attacks.api", "sumo_attacks.campaigns.results", "sumo_attacks.run.detection",
           "sumo_attacks.run.mitigation", "sumo_attacks.run.devices")

RunFn = Callable[[Any], Any]
FailFn = Callable[[Any, str], Any]
#: called with each result; returns further tasks to queue (reproduce's mitigated twins and figures)
ThenFn = Callable[[Any], Iterable[Any]]


def mp_context():
    """'forkserver' where the platform has it (Linux), else 'spawn': no fork of a SUMO process."""
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(list(PRELOAD))
    return ctx


def check_timeout(timeout_s: float | None) -> float | None:
    """A per-run timeout in seconds (None or 0: none)."""
    if timeout_s is None or timeout_s == 0:
        return None
    if isinstance(timeout_s, bool) or not isinstance(timeout_s, (int, float)) or not timeout_s > 0:
        raise ConfigError("--run-timeout", str(timeout_s), "expected a number of seconds > 0 (0: no timeout)")
    return float(timeout_s)


def timeout_error(timeout_s: float) -> str:
    return f"timeout after {timeout_s:g} s"


def error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _worker_main(conn, run_fn: RunFn, parent_pid: int, levels: dict, environ: dict | None = None) -> None:
    """A worker process: receive a task, run it, send ("ok", result) or ("error", text), after the
    ("log", record) messages of the run; None stops."""
    adopt_environment(environ)  # the parent's now, not the forkserver's from its start
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the terminal's Ctrl-C reaches the whole group: the parent's to handle
    exit_with_parent(parent_pid, 3)  # killed with SIGKILL: no worker outlives it
    lock = threading.Lock()  # one message at a time on the pipe, from any thread
    log_to_parent(conn, lock, levels)
    gc.freeze()  # the modules preloaded in the forkserver stay: no collection in this worker walks them again
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        try:
            reply = ("ok", run_fn(task))
        except Exception as exc:  # noqa: BLE001 - the task function itself broke: reported, the worker goes on
            reply = ("error", error_text(exc))
        try:
            with lock:
                conn.send(reply)
        except OSError:  # the parent is gone (killed): nobody to tell
            return


class _Worker:
    """One worker process and the task it runs (the watchdog kills it when the task is late)."""

    def __init__(self, ctx, run_fn: RunFn):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child, run_fn, os.getpid(), logging_levels(), dict(os.environ)),
                                   name="sumo-attacks-worker")
        self.process.start()
        child.close()
        self.task: Any = None
        self.deadline = float("inf")

    def give(self, task: Any, timeout_s: float | None) -> None:
        self.task = task
        self.deadline = time.monotonic() + timeout_s if timeout_s else float("inf")
        self.conn.send(task)

    def take(self) -> tuple[Any, tuple[str, Any]] | None:
        """(task, reply) of a finished task, reply ("died", text) when the process is gone; None when
        the message was a log record of the task's (logged here: the task goes on)."""
        try:
            reply = self.conn.recv()
        except (EOFError, OSError):
            self.process.join(STOP_GRACE_S)
            code = self.process.exitcode
            reply = ("died", f"WorkerDied: the worker process died while running it (exit code {code}; SUMO crashed?)")
        if reply[0] == "log":
            log_here(reply[1])
            return None
        task, self.task, self.deadline = self.task, None, float("inf")
        return task, reply

    def finish(self, timeout_s: float | None) -> tuple[Any, tuple[str, Any]] | None:
        """take() until the task's reply (its log records logged here); None when none came within
        timeout_s (None: wait as long as it takes)."""
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while wait([self.conn], timeout=None if end is None else max(0.0, end - time.monotonic())):
            taken = self.take()
            if taken is not None:
                return taken
        return None

    def kill(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join(STOP_GRACE_S)
        self.conn.close()

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except (OSError, ValueError):
            pass
        self.process.join(STOP_GRACE_S)
        if self.process.is_alive():
            self.kill()
        else:
            self.conn.close()


class LocalExecutor:
    """`workers` worker processes on this machine; at most one run per worker at a time."""

    name = "local"

    def __init__(self, workers: int, run_fn: RunFn, fail_fn: FailFn, timeout_s: float | None = DEFAULT_RUN_TIMEOUT_S):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError("--workers", str(workers), "expected a whole number >= 1")
        self.workers = workers
        self.run_fn, self.fail_fn = run_fn, fail_fn
        self.timeout_s = check_timeout(timeout_s)

    def __enter__(self) -> "LocalExecutor":
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def map_unordered(self, tasks: Iterable[Any], then: ThenFn | None = None) -> Iterator[Any]:
        pending = deque(tasks)
        if not pending:
            return
        ctx = mp_context()
        idle: list[_Worker] = []
        busy: dict[Any, _Worker] = {}  # conn -> worker
        retried: set[str] = set()  # runs whose worker died once: run again (it may have been killed from outside)
        try:
            while pending or busy:
                while pending and len(busy) < self.workers:
                    worker = idle.pop() if idle else _Worker(ctx, self.run_fn)
                    worker.give(pending.popleft(), self.timeout_s)
                    busy[worker.conn] = worker
                deadline = min(w.deadline for w in busy.values())
                ready = wait(list(busy), timeout=max(0.0, deadline - time.monotonic()) if deadline != float("inf") else None)
                results = []
                for conn in ready:
                    worker = busy.pop(conn)
                    taken = worker.take()
                    if taken is None:  # a log record of the run's: it goes on
                        busy[conn] = worker
                        continue
                    task, (status, value) = taken
                    if status == "ok":
                        results.append(value)
                        idle.append(worker)
                    elif status == "died":
                        worker.kill()
                        if task.run_id not in retried:
                            retried.add(task.run_id)
                            log.warning("run %s: its worker process died; running it again", task.run_id)
                            pending.appendleft(task)
                        else:
                            log.warning("run %s failed: %s", task.run_id, value)
                            results.append(self.fail_fn(task, value))
                    else:
                        idle.append(worker)
                        results.append(self.fail_fn(task, value))
                now = time.monotonic()
                for conn, worker in list(busy.items()):
                    if worker.deadline <= now:  # hung (or far too slow): only killing its process stops libsumo
                        busy.pop(conn)
                        task = worker.task
                        worker.kill()
                        log.warning("run %s failed: %s", task.run_id, timeout_error(self.timeout_s))
                        results.append(self.fail_fn(task, timeout_error(self.timeout_s)))
                for result in results:
                    if then is not None:
                        pending.extend(then(result))
                    yield result
        finally:
            # stopped early (Ctrl-C, SIGTERM, the consumer gone): the runs in flight finish and publish, within their timeout
            if busy and sys.exc_info()[0] is KeyboardInterrupt:
                log.warning("interrupted: waiting for the %d run(s) in flight to finish (Ctrl-C again to stop them now)", len(busy))
            stop_now, finished = False, None  # a second interrupt: the runs still in flight are killed, not waited for
            for worker in list(busy.values()):
                left = worker.deadline - time.monotonic()
                if not stop_now:
                    try:
                        finished = worker.finish(None if left == float("inf") else max(0.0, left))
                    except KeyboardInterrupt:
                        stop_now, finished = True, None
                if finished is not None and not stop_now:
                    worker.stop()
                else:
                    worker.kill()
            for worker in idle:
                worker.stop()


def run_in_child(run_fn: RunFn, fail_fn: FailFn, task: Any, timeout_s: float | None) -> Any:
    """Run one task in a fresh worker process with the timeout (for an executor whose own workers
    are not ours to kill, such as Dask's); in this process when it may not start children."""
    if multiprocessing.current_process().daemon:  # a daemonic Dask worker: no timeout possible
        log.warning("run %s runs without its timeout: the worker process is daemonic "
                    "(set distributed.worker.daemon: false)", getattr(task, "run_id", "?"))
        try:
            return run_fn(task)
        except Exception as exc:  # noqa: BLE001
            return fail_fn(task, error_text(exc))
    worker = _Worker(mp_context(), run_fn)
    try:
        worker.give(task, timeout_s)
        remaining = worker.deadline - time.monotonic()
        finished = worker.finish(remaining if remaining != float("inf") else None)
        if finished is None:
            worker.kill()
            return fail_fn(task, timeout_error(timeout_s))
        _, (status, value) = finished
        return value if status == "ok" else fail_fn(task, value)
    finally:
        worker.stop()


class DaskExecutor:
    """Runs on a Dask distributed cluster: an existing one (`scheduler`) or a LocalCluster.

    The cluster's workers must see `--out` at the same path (one machine, or a shared
    filesystem). A LocalCluster has `workers` single-threaded worker processes. Each run is a
    child process of its Dask worker, so the timeout can kill it (the workers of an existing
    cluster need `distributed.worker.daemon: false` for that).
    """

    name = "dask"

    def __init__(self, workers: int, run_fn: RunFn, fail_fn: FailFn, scheduler: str | None = None,
                 timeout_s: float | None = DEFAULT_RUN_TIMEOUT_S):
        try:
            import distributed  # noqa: F401 - optional dependency, checked before anything runs
        except ImportError:
            raise ConfigError("--executor", "dask", "needs the dask distributed package: pip install 'dask[distributed]'") from None
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError("--workers", str(workers), "expected a whole number >= 1")
        self.workers = workers
        self.scheduler = scheduler
        self.run_fn, self.fail_fn = run_fn, fail_fn
        self.timeout_s = check_timeout(timeout_s)
        self._cluster = None
        self._client = None
        self._logger_level = logging.NOTSET

    def __enter__(self) -> "DaskExecutor":
        import dask
        from distributed import Client, LocalCluster  # optional dependency: imported only when used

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
            with dask.config.set({"distributed.worker.daemon": False}):  # a run is a child process of its worker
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

    def map_unordered(self, tasks: Iterable[Any], then: ThenFn | None = None) -> Iterator[Any]:
        from distributed import as_completed

        if self._client is None:
            raise RuntimeError("use DaskExecutor as a context manager")
        by_key: dict[str, Any] = {}
        futures: list = []

        def submit(task: Any):
            # key = run id: the scheduler never runs the same run twice at once
            future = self._client.submit(run_in_child, self.run_fn, self.fail_fn, task, self.timeout_s,
                                         key=f"sumo-attacks-{task.run_id}", pure=False)
            by_key[future.key] = task
            futures.append(future)
            return future

        queue = as_completed([submit(t) for t in tasks])
        try:
            for future in queue:
                task = by_key[future.key]
                try:
                    result = future.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker, a lost worker, ...
                    result = self.fail_fn(task, error_text(exc))
                future.release()
                if then is not None:
                    for more in then(result):
                        queue.add(submit(more))
                yield result
        finally:
            for future in futures:
                if not future.done():
                    future.cancel()


def make_executor(kind: str, workers: int, run_fn: RunFn, fail_fn: FailFn, scheduler: str | None = None,
                  timeout_s: float | None = DEFAULT_RUN_TIMEOUT_S):
    """The executor of `kind` ("local" or "dask"), checked before anything runs."""
    if kind not in EXECUTORS:
        raise ConfigError("--executor", kind, f"expected one of {', '.join(EXECUTORS)}")
    if scheduler and kind != "dask":
        raise ConfigError("--scheduler", scheduler, "needs --executor dask")
    if kind == "dask":
        return DaskExecutor(workers, run_fn, fail_fn, scheduler, timeout_s)
    return LocalExecutor(workers, run_fn, fail_fn, timeout_s)
