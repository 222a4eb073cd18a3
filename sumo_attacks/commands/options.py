"""Parsing of the command-line values that several subcommands share."""

from __future__ import annotations

import math
import re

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


#: a plain decimal number as written on a command line (float() would also take "1_0", "١" or "nan")
_DECIMAL = re.compile(r"\s*[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?\s*", re.ASCII)
#: a vehicle number of the ring (int() would also take "1_0", "+1" or "١")
_VEHICLE_NUMBER = re.compile(r"\s*\d+\s*", re.ASCII)


def parse_window(text: str) -> list[float]:
    start, sep, end = text.partition(":")
    if not (_DECIMAL.fullmatch(start) and _DECIMAL.fullmatch(end)):
        raise ConfigError("--window", text, "expected START:END in seconds, e.g. 60:90")
    try:
        window = [float(start), float(end)]
    except ValueError:
        raise ConfigError("--window", text, "expected START:END in seconds, e.g. 60:90") from None
    if not sep or not all(math.isfinite(x) for x in window):
        raise ConfigError("--window", text, "expected START:END in seconds, e.g. 60:90")
    return window


def parse_ring_targets(text: str) -> list[int]:
    """`ids:1,5,6` on the paper's ring, whose vehicles are numbered 1..N."""
    kind, sep, rest = text.partition(":")
    if kind != "ids" or not sep or not rest:
        raise ConfigError("--targets", text, "expected ids:ID[,ID...] on a ring scenario, e.g. ids:1,5,6")
    out = []
    for item in rest.split(","):
        try:
            if not _VEHICLE_NUMBER.fullmatch(item):
                raise ValueError(item)
            out.append(int(item))
        except ValueError:
            raise ConfigError("--targets", text, f"vehicle id {item!r} is not a vehicle number of the ring") from None
    return out
