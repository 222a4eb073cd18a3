"""The project's error types: bad input is a ConfigError, SUMO failing is a SimulationError."""

from __future__ import annotations

import difflib
from typing import Iterable


class SumoAttacksError(Exception):
    """Base class of every error the CLI turns into a one-line message."""

    exit_code = 1


class ConfigError(SumoAttacksError, ValueError):
    """Bad input: names the file (or option), the field and what was expected. Exit code 2."""

    exit_code = 2

    def __init__(self, source: str, field: str, problem: str, *, text: str | None = None):
        self.source = source
        self.field = field
        self.problem = problem
        where = f"{source}: {field}" if source and field else (source or field)
        # `text`: the message as a person reads it, where it differs from source/field/problem
        # (a field set on the command line is named by the option as typed: `--window 100:200`)
        self.text = text
        super().__init__(text or f"{where}: {problem}")

    def __reduce__(self):  # pickled across processes (sumo_attacks/run/isolation.py) whole
        return (_rebuild_config_error, (type(self), self.source, self.field, self.problem, self.text))


def _rebuild_config_error(cls, source, field, problem, text):
    return cls(source, field, problem, text=text)


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """' (did you mean dpda?)' for a near miss among choices, else ''."""
    choices = list(choices)
    lowered = {c.lower(): c for c in choices}
    close = difflib.get_close_matches(word.lower(), list(lowered), n=1, cutoff=0.6)
    return f" (did you mean {lowered[close[0]]}?)" if close else ""


def os_error_text(exc: OSError) -> str:
    """One line for an OSError: the path(s) it names and the system's words (Not a directory, ...)."""
    paths = [str(p) for p in (exc.filename, exc.filename2) if p]
    what = exc.strerror or str(exc) or type(exc).__name__
    return f"{': '.join(paths)}: {what}" if paths else what


class SimulationError(SumoAttacksError, RuntimeError):
    """SUMO failed while running a simulation (crash, libsumo exception, bad net at load)."""

    exit_code = 1
