"""SUMO command-line options as SUMO reads them (the options a user passes after `--`)."""

from __future__ import annotations

import math
import os
import re

from sumo_attacks.core.errors import ConfigError

_ENVIRONMENT = re.compile(r"\$\{(.+?)\}")


def substitute_environment(text: str) -> str:
    """`${NAME}` replaced by the environment variable NAME, as SUMO reads its option values and
    an additional file's output paths (an unset variable: empty, as in SUMO; measured, 1.28)."""
    return _ENVIRONMENT.sub(lambda m: os.environ.get(m.group(1), ""), text) if "${" in text else text


def environment_note(text: str) -> str:
    """What an error about a value with `${NAME}` in it should add: the variables that are not set."""
    unset = [m.group(1) for m in _ENVIRONMENT.finditer(text) if m.group(1) not in os.environ]
    return f"; {text!r} with {', '.join(unset)} not set in the environment" if unset else ""


def options_from_args(args: list[str]) -> dict[str, str]:
    """`--end 600`, `-e 600` and `--end=600` from the options after `--`."""
    out: dict[str, str] = {}
    i = 0
    while i < len(args):
        a = args[i]
        if a.startswith("-") and len(a) > 1:
            name = a.lstrip("-")
            if "=" in name:
                key, _, value = name.partition("=")
                out[key] = substitute_environment(value)
            elif i + 1 < len(args) and not (args[i + 1].startswith("-") and len(args[i + 1]) > 1 and not is_number(args[i + 1])):
                out[name] = substitute_environment(args[i + 1])
                i += 1
        i += 1
    return out


def without_options(args, names) -> list[str]:
    """args without `--NAME VALUE` and `--NAME=VALUE` of these names (`-N VALUE` of a one-letter name)."""
    flags = {f"--{n}" for n in names} | {f"-{n}" for n in names if len(n) == 1}
    out, skip = [], False
    for a in args:
        if skip:
            skip = False
        elif a in flags:
            skip = True
        elif not any(a.startswith(f"--{n}=") for n in names):
            out.append(a)
    return out


def is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


#: what SUMO reads as true in a boolean option
SUMO_TRUE = ("true", "1", "yes", "on", "x")
#: why a mesoscopic simulation is refused (`run --sumocfg` and attach)
MESOSIM_PROBLEM = ("true: a mesoscopic simulation moves queues, not vehicles with a car-following model, so there "
                   "is nothing for an attack to corrupt; run it microscopically (mesosim false)")


def is_true(text: str) -> bool:
    """A boolean option's value as SUMO reads it."""
    return text.strip().lower() in SUMO_TRUE


def switched_on(file_options: dict, args: list[str] | tuple[str, ...], name: str) -> str | None:
    """Where a boolean SUMO option is switched on: "args" (the options after `--`, which win over the
    file), "file" (the sumocfg), or None when it is off."""
    for i, a in enumerate(args):
        if a == f"--{name}":
            value = args[i + 1] if i + 1 < len(args) and not args[i + 1].startswith("-") else "true"
        elif a.startswith(f"--{name}="):
            value = a.split("=", 1)[1]
        else:
            continue
        return "args" if is_true(value) else None
    return "file" if is_true(file_options.get(name, "")) else None


def parse_time_s(text: str, source: str, field_name: str) -> float:
    """SUMO time values: seconds (`3600`, `12.5`) or `[[D:]H:]M:S`."""
    parts = text.strip().split(":")
    try:
        numbers = [float(x) for x in parts]
    except ValueError:
        raise ConfigError(source, field_name, f"expected a time in seconds, got {text!r}") from None
    if len(numbers) > 4:
        raise ConfigError(source, field_name, f"expected a time in seconds, got {text!r}")
    factors = (86400.0, 3600.0, 60.0, 1.0)[-len(numbers):]
    value = sum(n * f for n, f in zip(numbers, factors))
    if not math.isfinite(value):
        raise ConfigError(source, field_name, f"expected a finite time, got {text!r}")
    return value
