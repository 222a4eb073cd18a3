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

    def __init__(self, source: str, field: str, problem: str, *, sep: str = ": "):
        self.source = source
        self.field = field
        self.problem = problem
        where = f"{source}: {field}" if source and field else (source or field)
        super().__init__(f"{where}{sep}{problem}")  # sep " " where the problem continues the sentence


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """' (did you mean dpda?)' for a near miss among choices, else ''."""
    choices = list(choices)
    lowered = {c.lower(): c for c in choices}
    close = difflib.get_close_matches(word.lower(), list(lowered), n=1, cutoff=0.6)
    return f" (did you mean {lowered[close[0]]}?)" if close else ""


class SimulationError(SumoAttacksError, RuntimeError):
    """SUMO failed while running a simulation (crash, libsumo exception, bad net at load)."""

    exit_code = 1
