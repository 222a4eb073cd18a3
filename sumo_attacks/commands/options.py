"""Parsing of the command-line values that several subcommands share."""

from __future__ import annotations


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


