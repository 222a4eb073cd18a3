"""Log messages of a child process, logged in the process that started it.

A run's child process (sumo_attacks/run/isolation.py) and the campaign workers
(sumo_attacks/campaigns/executors.py) send each log record to their parent over the pipe they
answer on, as ("log", record); the parent hands it to its own logger of the same name, so the
message reaches the caller's handlers (a file, a captured stderr, pytest's caplog) as it would from
a run in the caller's process, whether the child was forked or started by the forkserver. The
child makes records at the parent's levels (`logging_levels`, read when the child starts) and its
own handlers, inherited or not, write nothing.
"""

from __future__ import annotations

import logging
import threading


def logging_levels() -> dict:
    """What the child needs to make the messages this process's logging takes: the level of every
    logger that has one set (root: ""), and logging.disable's level."""
    manager = logging.root.manager
    levels = {name: lg.level for name, lg in manager.loggerDict.items() if isinstance(lg, logging.Logger) and lg.level}
    return {"levels": {**levels, "": logging.root.level}, "disable": manager.disable}


class _ToParent(logging.Handler):
    """Sends each record, its message formatted and its exception as text, to the parent."""

    def __init__(self, send, lock: threading.Lock):
        super().__init__()
        self._send, self._lock = send, lock

    def emit(self, record: logging.LogRecord) -> None:
        try:
            record = _plain(record)
            with self._lock:
                self._send.send(("log", record))
        except Exception:  # noqa: BLE001 - the parent is gone, or the record cannot be sent: as logging does
            self.handleError(record)


def _plain(record: logging.LogRecord) -> logging.LogRecord:
    """A copy of record that pickles: the message formatted with its arguments, the exception as text."""
    out = logging.makeLogRecord(record.__dict__)
    out.msg, out.args = record.getMessage(), None
    if record.exc_info:
        out.exc_text = logging.Formatter().formatException(record.exc_info)
    out.exc_info = None
    return out


def log_to_parent(send, lock: threading.Lock, setup: dict) -> None:
    """Every record of this process goes to the parent (one handler, on the root logger), at the
    parent's levels; the handlers a forked child inherited write nothing here."""
    manager = logging.root.manager
    for lg in [logging.root, *(x for x in manager.loggerDict.values() if isinstance(x, logging.Logger))]:
        for handler in list(lg.handlers):
            lg.removeHandler(handler)
        lg.propagate = True
    for name, level in setup["levels"].items():
        logging.getLogger(name or None).setLevel(level)
    logging.disable(setup["disable"])
    logging.root.addHandler(_ToParent(send, lock))


def log_here(record: logging.LogRecord) -> None:
    """A record of the child's, handled by this process's logger of the same name (its handlers,
    filters and propagation)."""
    logger = logging.getLogger(record.name if record.name != "root" else None)
    if logger.isEnabledFor(record.levelno):
        logger.handle(record)
