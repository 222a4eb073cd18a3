"""The project's error types: bad input is a ConfigError, SUMO failing is a SimulationError."""

from __future__ import annotations


class SumoAttacksError(Exception):
    """Base class of every error the CLI turns into a one-line message."""

    exit_code = 1


class ConfigError(SumoAttacksError, ValueError):
    """Bad input: names the file (or option), the field and what was expected. Exit code 2."""

    exit_code = 2

    def __init__(self, source: str, field: str, problem: str):
        self.source = source
        self.field = field
        self.problem = problem
        where = f"{source}: {field}" if source and field else (source or field)
        super().__init__(f"{where}: {problem}")

    def __reduce__(self):  # pickled across processes (sumo_attacks/run/isolation.py) with its three parts
        return (type(self), (self.source, self.field, self.problem))


class SimulationError(SumoAttacksError, RuntimeError):
    """SUMO failed while running a simulation (crash, libsumo exception, bad net at load)."""

    exit_code = 1
