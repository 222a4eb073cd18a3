"""Connecting to SUMO and reading its errors: a private traci connection, the backends' error types."""

from __future__ import annotations

def error_types(api) -> tuple[type[BaseException], ...]:
    return tuple(
        e for e in (getattr(api, "TraCIException", None), getattr(getattr(api, "exceptions", None), "FatalTraCIError", None)) if e
    )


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
    proc = subprocess.Popen([*cmd, "--remote-port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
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


def float_or(text: str, default: float) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return default


def first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]
