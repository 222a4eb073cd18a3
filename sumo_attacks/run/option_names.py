"""How a person typed a scenario field on the command line: `attack.window_s` is `--window 100:200`,
`attack.params.delay_s` is `--set delay_s=6` (error messages name the option, not the internal field)."""

from __future__ import annotations

from typing import Any


#: the command-line option that sets a scenario field (others are `--set FIELD=VALUE`)
OPTION_OF = {"attack.window_s": "--window", "attack.name": "--attack", "attack.targets": "--targets",
             "fleet.powertrain": "--powertrain"}


def _shown(path: str, value: Any) -> str:
    """A field's value as the user typed it on the command line (`--window 100:200`)."""
    if path == "attack.window_s" and isinstance(value, (list, tuple)):
        return ":".join(f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v) for v in value)
    if isinstance(value, (list, tuple)):
        return ("ids:" if path == "attack.targets" else "") + ",".join(str(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def option_text(path: str, value: Any = None) -> str:
    """`--window 100:200`, `--set delay_s=6`, `--set simulation.seed=3` for an overridden field."""
    if path in OPTION_OF:
        return OPTION_OF[path] + ("" if value is None else f" {_shown(path, value)}")
    key = path[len("attack.params."):] if path.startswith("attack.params.") else path
    return f"--set {key}" + ("" if value is None else f"={_shown(path, value)}")


def lookup(data: dict, path: str) -> Any:
    """The value at a dotted path of a scenario dict (None when absent)."""
    node: Any = data
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node
