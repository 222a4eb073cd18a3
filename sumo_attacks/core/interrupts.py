"""Ctrl-C and `kill PID` (SIGTERM): one way of stopping, and the few steps they must not cut in two.

`sigterm_as_interrupt()` makes SIGTERM raise KeyboardInterrupt, as Ctrl-C does, so that every
command cleans up the same way (its work folders removed, its child processes stopped) and exits
130 with one line. `interrupt_once()` is for a child process (a run, sumo_attacks/run/isolation.py):
the first SIGINT or SIGTERM raises KeyboardInterrupt, any later one is ignored, so the signal the
terminal sends to the whole process group and the one its parent forwards do not interrupt the
child's own cleanup. `deferred_interrupts()` holds SIGINT and SIGTERM back while a few renames
publish a finished run (sumo_attacks/run/publish.py) and raises the interrupt once they are done.
`blocked_stop_signals()` holds them back while a child process is started.

Signal handlers can only be set in the main thread; elsewhere these do nothing.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from typing import Iterator

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt while the block runs (the previous handler is restored)."""
    if not _main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _ignore(signum, frame) -> None:
    pass


def interrupt_once() -> None:
    """From now on the first SIGINT or SIGTERM raises KeyboardInterrupt; the ones after it are ignored."""
    if not _main_thread():
        return

    def first(signum, frame) -> None:
        for sig in STOP_SIGNALS:  # a Python no-op, not SIG_IGN: a signal already caught would be
            signal.signal(sig, _ignore)  # reported as "ignored due to race condition" on stderr
        raise KeyboardInterrupt

    for sig in STOP_SIGNALS:
        signal.signal(sig, first)


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """SIGINT and SIGTERM that arrive while the block runs take effect when it has finished
    (the handler that was in place is then called, or the signal sent again); the block itself is
    not cut short."""
    if not _main_thread():
        yield
        return
    caught: list[int] = []

    def hold(signum, frame) -> None:
        caught.append(signum)

    previous = {sig: signal.signal(sig, hold) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if caught:
            _deliver(caught[0], previous[caught[0]])


def _deliver(signum: int, handler) -> None:
    if callable(handler):
        handler(signum, None)
    elif handler == signal.SIG_DFL:
        os.kill(os.getpid(), signum)
    # SIG_IGN (or None: a handler not set from Python): the signal is dropped, as it would have been


@contextlib.contextmanager
def blocked_stop_signals() -> Iterator[None]:
    """SIGINT and SIGTERM blocked (held by the kernel, not lost) while the block runs: a child forked
    in it starts with them blocked and unblocks them (`unblock_stop_signals`) once its handlers are
    set, so a Ctrl-C as it starts does not end it before it can clean up."""
    if not _main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def unblock_stop_signals() -> None:
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
