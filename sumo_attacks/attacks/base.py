"""The attack contract and the registry every attack module registers itself in.

An attack is a frozen dataclass whose fields are its parameters (units in their names, unit and
meaning in the field metadata) and whose `perceive` maps what an attacked vehicle truly
perceives to what the attacker makes it perceive. It holds no per-vehicle state: everything it
needs from the past comes from the vehicle's History, so one instance serves every target.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass
from typing import Any, ClassVar

from sumo_attacks.core.errors import ConfigError, did_you_mean
from sumo_attacks.core.registry import Registry
from sumo_attacks.core.perception import History, Perceived, Perception

_REGISTRY: Registry = Registry("an attack")


#: upper bound of every parameter counted in vehicles (a leader chain that deep is read each step)
MAX_VEHICLES_PARAM = 1000


def param(
    default: Any,
    unit: str,
    doc: str,
    *,
    choices: tuple | None = None,
    minimum: float | None = None,
    maximum: float | None = None,
):
    """A dataclass field describing one attack parameter."""
    metadata = {"unit": unit, "doc": doc, "choices": choices, "minimum": minimum}
    if maximum is not None:
        metadata["maximum"] = maximum
    return dataclasses.field(default=default, metadata=metadata)


@dataclass(frozen=True)
class Attack:
    """Base of every attack. Subclasses set `name`, `summary`, `equation` and implement `perceive`."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    equation: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            choices = f.metadata.get("choices")
            minimum = f.metadata.get("minimum")
            if choices is not None and value not in choices:
                raise ConfigError("attack", f.name, f"expected one of {', '.join(map(str, choices))}, got {value!r}")
            if isinstance(value, float) and not math.isfinite(value):
                raise ConfigError("attack", f.name, f"expected a finite number, got {value!r}")
            if minimum is not None and value < minimum:
                raise ConfigError("attack", f.name, f"expected a value >= {minimum:g}, got {value!r}")
            maximum = f.metadata.get("maximum")
            if maximum is None and f.metadata.get("unit") == "vehicles" and isinstance(value, int):
                maximum = MAX_VEHICLES_PARAM
            if maximum is not None and isinstance(value, (int, float)) and value > maximum:
                raise ConfigError("attack", f.name, f"expected a value <= {maximum:g}, got {value!r}")

    # what the controller must collect for this attack --------------------------------------
    @property
    def vehicles_ahead(self) -> int:
        """How many vehicles of the leader chain `perceive` reads (1 = the immediate leader)."""
        return 1

    @property
    def history_s(self) -> float:
        """How many seconds of past perceptions `perceive` may look back."""
        return 0.0

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        """The corrupted IDM input at now.time_s; `onset` is the truth when the current window opened."""
        raise NotImplementedError


def register(cls: type[Attack]) -> type[Attack]:
    """Class decorator: add an attack to the registry; a second one of the same name is refused."""
    return _REGISTRY.register(cls)


def registered() -> dict[str, type[Attack]]:
    return _REGISTRY.registered()


def parameters(cls: type[Attack]) -> list[dict[str, Any]]:
    """name, type, default, unit and doc of every parameter of an attack class."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        out.append(
            {
                "name": f.name,
                "type": hints[f.name],
                "default": f.default,
                "unit": f.metadata.get("unit", ""),
                "doc": f.metadata.get("doc", ""),
                "choices": f.metadata.get("choices"),
            }
        )
    return out


def _coerce(value: Any, kind: type, name: str) -> Any:
    if kind is bool:
        if isinstance(value, bool):
            return value
    elif kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif kind is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif kind is str:
        if isinstance(value, str):
            return value
    raise ConfigError("attack", name, f"expected {kind.__name__}, got {type(value).__name__} {value!r}")


def canonical_attack_name(name: str) -> str:
    """The registered name of an attack given in any case (`DPDA` -> `dpda`); unknown names unchanged."""
    if not isinstance(name, str):
        return name
    registry = registered()
    if name in registry:
        return name
    folded = {n.lower(): n for n in registry}
    return folded.get(name.lower(), name)


def build_attack(name: str, params: dict[str, Any] | None = None) -> Attack:
    """An attack instance from its registered name (any case) and parameters given by bare name."""
    registry = registered()
    name = canonical_attack_name(name)
    if name not in registry:
        raise ConfigError("attack", "attack", f"unknown attack {name!r}{did_you_mean(str(name), registry)} "
                                              f"(registered: {', '.join(registry)})")
    cls = registry[name]
    spec = {p["name"]: p for p in parameters(cls)}
    kwargs = {}
    for key, value in (params or {}).items():
        if not isinstance(key, str):  # before: an AttributeError from the did-you-mean
            raise ConfigError("attack", repr(key), f"expected a parameter name (a string) of attack {name!r}")
        if key not in spec:
            known = ", ".join(spec) or "none"
            raise ConfigError("attack", key, f"unknown parameter of attack {name!r}{did_you_mean(key, spec)} "
                                             f"(its parameters: {known})")
        kwargs[key] = _coerce(value, spec[key]["type"], key)
    return cls(**kwargs)
