"""Connecting to SUMO and reading its errors: a private traci connection, the backends' error types."""

from __future__ import annotations

import os
import signal
import sys
import threading

_PR_SET_PDEATHSIG = 1  # prctl(2)


def error_types(api) -> tuple[type[BaseException], ...]:
    return tuple(
        e for e in (getattr(api, "TraCIException", None), getattr(getattr(api, "exceptions", None), "FatalTraCIError", None)) if e
    )


#: the calls made for every command, which libsumo's Python wrappers only pass on to its SWIG module
_PASS_THROUGH = (("vehicle", "getFollowSpeed"), ("vehicle", "getStopSpeed"), ("vehicle", "getStops"), ("vehicle", "setSpeed"),
                 ("vehicle", "getJunctionFoes"), ("vehicle", "getNextTLS"), ("vehicle", "getBestLanes"))


def raw_libsumo(api):
    """libsumo's SWIG module (`libsumo._libsumo`) when `api` is libsumo and its Python wrappers of the
    calls in _PASS_THROUGH do nothing but pass their arguments on to it (`_libsumo.vehicle_setSpeed`
    for `vehicle.setSpeed`): calling it directly is the same call, one Python call fewer. None
    otherwise (traci, or a libsumo whose wrappers do more)."""
    raw = getattr(api, "_libsumo", None)
    if raw is None or getattr(api, "__name__", "") != "libsumo":
        return None
    for domain, name in _PASS_THROUGH:
        code = getattr(getattr(getattr(api, domain, None), name, None), "__code__", None)
        if code is None or code.co_names != ("_libsumo", f"{domain}_{name}") or not hasattr(raw, f"{domain}_{name}"):
            return None
    return raw


_CONSTANTS = None


def traci_constants():
    """traci.constants (imported on first use; kept: the session asks for it per vehicle and step)."""
    global _CONSTANTS
    if _CONSTANTS is None:
        import traci.constants

        _CONSTANTS = traci.constants
    return _CONSTANTS


#: [s] a sumo process that refused its input gets this long to exit (and write why) before it is killed
EXIT_GRACE_S = 3.0


def connect_traci(traci_module, cmd: list[str], relay_out: list | None = None):
    """A private traci connection (not traci's global default one) to a fresh sumo process.

    traci.start would register a process-wide "default" connection and poll for it once a
    second, printing "Retrying"; this connects every 20 ms, quietly, and a failed start leaves
    nothing registered that would block the next one. The process's stderr and stdout are read
    by StderrRelays (sumo/start_messages.py), appended to `relay_out`: held while it starts, then
    stderr passed on and stdout dropped.
    """
    import contextlib
    import io
    import subprocess

    from sumolib.miscutils import getFreeSocketPort

    from sumo_attacks.sumo.start_messages import StderrRelay

    port = getFreeSocketPort()
    proc = subprocess.Popen([*cmd, "--remote-port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=die_with_this_process())
    relays = (StderrRelay(proc.stderr), StderrRelay(proc.stdout, pass_on=False))  # stdout: dropped, as before
    for relay in relays:
        relay.start()
    if relay_out is not None:
        relay_out.extend(relays)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            connection = traci_module.connect(port, numRetries=1500, proc=proc, waitBetweenRetries=0.02)
        # sumo accepts the connection before it loads its inputs: a bad net shows up here
        connection.getVersion()
    except BaseException as exc:
        if isinstance(exc, Exception):  # a sumo that closed the connection writes its error as it exits: let it
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=EXIT_GRACE_S)
        proc.kill()
        proc.wait()
        raise
    for relay in relays:
        relay.release()
    return connection


def die_with_this_process():
    """A preexec_fn that makes a child process die (SIGKILL) when this process does, or None.

    A sumo started for a traci connection waits for its client for ever, and keeps running when the
    process that started it is killed before it connected (SIGKILL, which no cleanup survives). On Linux
    the kernel ends it instead (prctl PR_SET_PDEATHSIG, kept across exec). The signal comes when the
    *thread* that started the child ends, so only the main thread asks for it (the run's own process
    starts SUMO there); elsewhere, and on other systems, nothing changes (None).

    Between fork and exec only one thread exists in the child, and the locks other threads held are
    not released there, so the function runs nothing that could take one: the C function, resolved
    here in the parent, two system calls and _exit (no import, no logging, no allocation beyond
    Python's own under the child's GIL).
    """
    if not sys.platform.startswith("linux") or threading.current_thread() is not threading.main_thread():
        return None
    import ctypes

    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    prctl.argtypes = (ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong)
    prctl.restype = ctypes.c_int
    parent, kill = os.getpid(), int(signal.SIGKILL)
    getppid, exit_now = os.getppid, os._exit

    def set_death_signal() -> None:
        prctl(_PR_SET_PDEATHSIG, kill, 0, 0, 0)
        if getppid() != parent:  # this process died before the request took effect
            exit_now(1)

    return set_death_signal


def float_or(text: str, default: float) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return default


def first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]
