"""Run ids of a sweep: readable swept values and a hash of all settings, stable across file edits."""

from __future__ import annotations

import hashlib
import json
import re
from sumo_attacks.run.config import SUMOCFG_KEY
from pathlib import Path
from typing import Any, Mapping


RUN_ID_HASH_CHARS = 10  # hex digits of sha256 in a run id: 40 bits, collisions negligible per sweep
RUN_ID_READABLE_CHARS = 80
# swept keys shown first in a run id, in this order; the rest follow by name (not file order,
# so reordering a sweep file keeps its run ids)
ID_PRIORITY = ("scenario", SUMOCFG_KEY, "powertrain", "attack")


def swept_order(keys) -> tuple[str, ...]:
    """Swept keys in run-id order."""
    return tuple(sorted(keys, key=lambda k: (ID_PRIORITY.index(k) if k in ID_PRIORITY else len(ID_PRIORITY), k)))


def canonical(value: Any) -> Any:
    """Settings as hashed: 6 and 6.0 are the same run; tuples are lists."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): canonical(v) for k, v in value.items()}
    return str(value)


def settings_hash(settings: Mapping[str, Any]) -> str:
    text = json.dumps(canonical(dict(settings)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:RUN_ID_HASH_CHARS]


def _value_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "+".join(_value_text(v) for v in value)
    return str(value)


def _slug(key: str, value: Any) -> str:
    if key in ("scenario", SUMOCFG_KEY) and isinstance(value, str):
        text = Path(value).stem if ("/" in value or value.endswith((".toml", ".sumocfg"))) else value
    elif key in ("powertrain", "attack"):
        text = _value_text(value)
    else:
        text = f"{key.split('.')[-1]}-{_value_text(value)}"
    return re.sub(r"[^A-Za-z0-9._+-]+", "-", text).strip("-_")


def run_id(settings: Mapping[str, Any], swept: tuple[str, ...] = ()) -> str:
    """`paper-IV_ev_dpda_delay_s-6.5__3f9c0a1b2d`: swept values to read, a hash of all settings.

    The hash covers every setting (not only the swept ones), so the same settings always give
    the same id and different settings different ids, whatever the sweep file looks like.
    """
    readable = "_".join(_slug(k, settings[k]) for k in swept if k in settings)[:RUN_ID_READABLE_CHARS].strip("_-")
    digest = settings_hash(settings)
    return f"{readable}__{digest}" if readable else digest
