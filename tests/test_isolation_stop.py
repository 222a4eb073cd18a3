"""An interrupted run's child (sumo_attacks/run/isolation.py: stop_child), without SUMO: it may clean up
within the grace, logging as it goes, and is killed only when it overstays."""

from __future__ import annotations

import logging
import multiprocessing
import signal
import threading
import time

from sumo_attacks.core.process_logs import log_to_parent, logging_levels
from sumo_attacks.run.isolation import stop_child

LOGGER = "sumo_attacks.test.cleanup"


def _cleans_up_chattily(send, levels: dict, lines: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # already interrupted: stop_child's SIGINT is not news
    log_to_parent(send, threading.Lock(), levels)
    for k in range(lines):  # 2000 records of 1 kB: far more than a pipe holds
        logging.getLogger(LOGGER).warning("cleaning %d %s", k, "x" * 1000)
    send.close()


def _hangs(send) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # hung inside SUMO: a signal reaches no Python code
    time.sleep(60)


def _start(target, *args):
    """The child forked with SIGINT already ignored: set only in the target, a SIGINT that came while a
    loaded machine was still starting the child interrupted its start (exit code 1, not the kill)."""
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=target, args=(send, *args))
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        child.start()
    finally:
        signal.signal(signal.SIGINT, before)
    send.close()
    return child, receive


def test_a_child_that_logs_while_it_cleans_up_finishes_and_its_messages_arrive(caplog):
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        child, receive = _start(_cleans_up_chattily, logging_levels(), 2000)
        time.sleep(0.5)  # by now it waits on the full pipe
        started = time.monotonic()
        stop_child(child, receive, 5.0)
    assert child.exitcode == 0, "killed before it was done"
    assert time.monotonic() - started < 5.0
    messages = [r.getMessage() for r in caplog.records if r.name == LOGGER]
    assert len(messages) == 2000 and messages[0].startswith("cleaning 0 ") and messages[-1].startswith("cleaning 1999 ")


def test_a_child_that_overstays_its_grace_is_killed():
    child, receive = _start(_hangs)
    started = time.monotonic()
    stop_child(child, receive, 0.5)
    assert child.exitcode == -9 and 0.5 <= time.monotonic() - started < 3.0
