"""Parsing of the command-line values that several subcommands share."""

from __future__ import annotations

import math
import re

from sumo_attacks.core.schedule import parse_window  # noqa: F401  (re-exported for the commands)
from sumo_attacks.core.targets import parse_ring_targets  # noqa: F401
from sumo_attacks.run.scenario import parse_value
from sumo_attacks.core.errors import ConfigError


def parse_sets(items: list[str] | None) -> dict:
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError("--set", item, "expected KEY=VALUE")
        out[key] = parse_value(value.strip())
    return out


