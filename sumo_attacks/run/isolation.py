"""One run in a child process of its own, so that SUMO crashing under it is an error, not a dead CLI.

libsumo runs SUMO inside the Python process: a segmentation fault or an abort in SUMO (a
hostile or broken input SUMO does not survive) ends the whole process. `run_isolated` runs
`sumo_attacks.run.runner.run` in a child process and turns the child's death into a
SimulationError (exit code 1) that says SUMO crashed, by which signal, and where SUMO's log is.
The run folder is left as it was: a crashed run never reaches publishing
(sumo_attacks/run/publish.py), so the previous complete run, if any, is still there, and a
fresh folder holds no run.json (unfinished).

The child is forked when this process has not loaded libsumo (the CLI never has: it is cheap,
about a millisecond, and the child inherits the already imported modules), and started through
the forkserver otherwise (a process that holds a simulation is never forked). The child dies
with the process that started it (Linux PR_SET_PDEATHSIG; a forkserver child polls for it), so
killing the CLI stops its run too; the sumo process of a traci run dies with the child in turn
(sumo_attacks/sumo/connection.py).

The child's log messages (the package's warnings, and what the caller's logging levels let through)
are sent to the process that started the run and logged there, by the logger that made them: they
reach the caller's own handlers (a file, a captured stderr, pytest's caplog) as a run in the same
process would, whichever way the child was started. The child's own handlers write nothing.

`sumo_attacks.api.run(settings, out_dir, isolated=True)` runs here too (the CLI's `run` and `rerun`
always do). `sumo_attacks.attach` runs in the user's own process and is not isolated: a SUMO crash
there ends the user's process, as it would without the plug-in.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Sequence

from sumo_attacks.core.errors import SimulationError, SumoAttacksError
from sumo_attacks.core.interrupts import blocked_stop_signals, interrupt_once, unblock_stop_signals
from sumo_attacks.core.child_process import adopt_environment, exit_with_parent
from sumo_attacks.core.process_logs import log_here, log_to_parent, logging_levels

#: [s] how long an interrupted child may take to clean up before it is killed
STOP_GRACE_S = 5.0
_PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class IsolatedRun:
    """The child's RunResult (sumo_attacks/run/runner.py) with the same fields. Not a RunResult:
    unpickling one would import the runner (traci, sumolib) here too, 0.3 s measured."""

    out_dir: Path
    metrics: list
    collisions: list
    first_collision_s: float | None
    attacked: tuple[str, ...]
    wall_time_s: float
    summary: dict
    targeted_metrics: list = field(default_factory=list)
    config: Any = None


def run_isolated(config, out_dir: Path, *, observers: Sequence = (), devices=None, workdir: Path | None = None) -> IsolatedRun:
    """`runner.run(config, out_dir, ...)` in a child process; its result, or its error raised here.
    With `workdir`, the child runs in that folder (relative paths in config are read from there;
    out_dir is made absolute first)."""
    out_dir = Path(out_dir) if workdir is None else Path(out_dir).absolute()
    ctx = _context()
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child_main, args=(send, config, out_dir, tuple(observers), devices, os.getpid(),
                                                  logging_levels(), workdir, dict(os.environ)), name="sumo-attacks-run")
    for stream in (sys.stdout, sys.stderr):  # a forked child would write what is still buffered again
        stream.flush()
    try:
        try:
            with blocked_stop_signals():  # the child unblocks them once its own handlers are set
                child.start()
            send.close()
            status, value = receive.recv()
            while status == "log":  # a message of the child's, logged here by the same logger
                log_here(value)
                status, value = receive.recv()
        except (EOFError, OSError):  # the child is gone without a word: SUMO took it down
            child.join()
            raise _death(child.exitcode, child.pid, out_dir, ctx.get_start_method()) from None
        # no join: the child is exiting (its teardown overlaps with ours); multiprocessing reaps it
    except KeyboardInterrupt:
        stop_child(child, receive, STOP_GRACE_S)  # told to stop, it cleans up its work folder
        raise
    finally:
        send.close()
        receive.close()
    if status == "ok":
        return value
    if status == "error":
        raise value
    raise RuntimeError(f"the run failed in its process:\n{value}")


def stop_child(child, receive, grace_s: float) -> None:
    """Tell an interrupted child to stop (SIGINT: `kill -INT PID` or SIGTERM reach only this
    process; a Ctrl-C the child got from the terminal too it does not count twice, see
    `interrupt_once`), wait up to grace_s for it to clean up and exit, then kill it. What it still
    sends is read meanwhile and its log messages logged: a child that logs while it cleans up
    would otherwise block on the full pipe and be killed before it is done. A second Ctrl-C kills
    it at once."""
    if child.pid is None:  # interrupted before it started
        return
    end = time.monotonic() + grace_s
    try:
        if child.is_alive():
            os.kill(child.pid, signal.SIGINT)
    except (ProcessLookupError, KeyboardInterrupt):
        pass
    try:
        while (left := end - time.monotonic()) > 0:
            if receive.poll(min(left, 0.1)):  # what it sent before it exited is read too, up to its EOF
                status, value = receive.recv()
                if status == "log":
                    log_here(value)
            elif not child.is_alive():
                break
    except (EOFError, OSError):  # the child closed the pipe: it is exiting
        child.join(max(0.0, end - time.monotonic()))
    except KeyboardInterrupt:
        pass
    if child.is_alive():
        child.kill()
    child.join()


def _context():
    if "libsumo" not in sys.modules and "fork" in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("fork")
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(["sumo_attacks.run.runner"])
    return ctx


def _child_main(send, config, out_dir: Path, observers, devices, parent_pid: int, levels: dict, workdir=None,
                environ: dict | None = None) -> None:
    adopt_environment(environ)  # the parent's now, not the forkserver's from its start
    interrupt_once()  # Ctrl-C from the terminal and the one the parent forwards: one interrupt, one cleanup
    unblock_stop_signals()  # blocked by the parent while it started this process (fork keeps the mask)
    _die_with_parent(parent_pid)
    if workdir is not None:
        os.chdir(workdir)
    lock = threading.Lock()  # one message at a time on the pipe, from any thread
    log_to_parent(send, lock, levels)
    from sumo_attacks.run.runner import run  # lazy: loads lxml, numpy, sumolib, traci

    try:
        result = run(config, out_dir, observers=observers, devices=devices)
        reply = ("ok", IsolatedRun(**{f.name: getattr(result, f.name) for f in fields(IsolatedRun)}))
    except KeyboardInterrupt:
        os._exit(130)
    except (SumoAttacksError, OSError) as exc:  # bad input, SUMO failing; a full disk, a read-only folder
        # without what caused it: where tblib's pickling is installed (Dask distributed installs it), a
        # pickled exception carries its chain and traceback, and libsumo's cause does not pickle
        exc.__cause__ = exc.__context__ = None
        reply = ("error", exc.with_traceback(None))
    except Exception:  # noqa: BLE001 - a bug, not a bad input: its traceback goes to the parent
        reply = ("bug", traceback.format_exc())
    with lock:
        try:
            send.send(reply)
        except (pickle.PicklingError, TypeError, AttributeError):
            exc = reply[1]
            send.send(("error", SimulationError(str(exc))) if reply[0] == "error" else ("bug", f"unpicklable result: {exc!r}"))
        send.close()


def _die_with_parent(parent_pid: int) -> None:
    """End this process when the one that started the run dies: the kernel's PR_SET_PDEATHSIG when
    that is our parent (fork, Linux), else a thread that polls it (a forkserver child)."""
    if os.getppid() == parent_pid and sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
        else:
            if os.getppid() != parent_pid:  # the parent died before the request took effect
                os._exit(1)
            return
    exit_with_parent(parent_pid, 1)


def _death(exitcode: int | None, pid: int | None, out_dir: Path, start_method: str = "fork") -> SimulationError:
    """The one-line error of a child that died without reporting."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        how = f"SUMO crashed: the run's process was killed by {name}"
    elif exitcode == 1 and start_method != "fork":
        # multiprocessing's forkserver imports the caller's main script again in the child: a run
        # started at its top level, unguarded, fails there before the run begins
        how = (f"the run's process ended with exit code 1 and no result (SUMO crashed, or the calling script starts "
               f"runs when imported: put them under `if __name__ == \"__main__\":`, the child imports it again)")
    else:
        how = f"the run's process ended with exit code {exitcode} and no result (SUMO crashed?)"
    logs = sorted(out_dir.glob(f".run-{pid}-*/sumo.log"))
    where = f"SUMO's log: {logs[0]}" if logs else "SUMO wrote no log file (its messages, if any, are above)"
    state = "keeps its previous run" if (out_dir / "run.json").is_file() else "holds no finished run"
    return SimulationError(f"{how}; {where}; {out_dir} {state}")
