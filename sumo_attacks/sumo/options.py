"""SUMO command-line options as SUMO reads them (the options a user passes after `--`)."""

from __future__ import annotations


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
                out[key] = value
            elif i + 1 < len(args) and not (args[i + 1].startswith("-") and len(args[i + 1]) > 1 and not is_number(args[i + 1])):
                out[name] = args[i + 1]
                i += 1
        i += 1
    return out


def is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False
