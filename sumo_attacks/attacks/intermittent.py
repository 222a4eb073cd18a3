"""`intermittent`: any registered attack switched on and off periodically within the window.

Beyond the paper: the on-off variant of any attack; Eq. in the class docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from sumo_attacks.attacks.base import Attack, build_attack, param, register
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.perception import History, Perceived, Perception


def parse_inner_params(text: str) -> dict[str, Any]:
    """'delay_s=6,hidden=2,include_lengths=true' -> {'delay_s': 6, 'hidden': 2, 'include_lengths': True}."""
    out: dict[str, Any] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        key, sep, raw = item.partition("=")
        key, raw = key.strip(), raw.strip()
        if not sep or not key:
            raise ConfigError("attack", "inner_params", f"expected KEY=VALUE items separated by commas, got {item!r}")
        out[key] = _literal(raw)
    return out


def _literal(raw: str) -> Any:
    if raw.lower() in ("true", "false"):
        return raw.lower() == "true"
    for kind in (int, float):
        try:
            return kind(raw)
        except ValueError:
            pass
    return raw.strip("\"'")


@register
@dataclass(frozen=True)
class Intermittent(Attack):
    """a(t) = inner(t) during the on-periods, a(t) = f(theta, v, s, dv) in the off-periods.

    The inner attack during the first on_s of every (on_s + off_s) after the onset, the truth otherwise.

    The on-off attack of the trust-management and misbehavior-detection literature: misbehave
    in bursts, behave in between, to evade detectors that need a persistent inconsistency. Each on-period is a fresh onset for the inner attack (FA freezes
    the speed at the start of each burst, DoS holds the message of the start of each burst).
    """

    name = "intermittent"
    summary = "the inner attack on for on_s, off for off_s, repeating from the onset"
    equation = "a(t) = inner(t) if (t - t~) mod (on + off) < on else f(theta, v, s, dv)"

    inner: str = param("ba", "", "the registered attack switched on and off")
    inner_params: str = param("", "", "its parameters as KEY=VALUE,KEY=VALUE")
    on_s: float = param(5.0, "s", "on-period", minimum=0.0)
    off_s: float = param(5.0, "s", "off-period", minimum=0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.inner == self.name:
            raise ConfigError("attack", "inner", "an intermittent attack cannot wrap another intermittent attack")
        if self.on_s + self.off_s <= 0.0:
            raise ConfigError("attack", "on_s", "on_s + off_s must be positive")
        try:
            _ = self.inner_attack  # validate the inner attack and its parameters now, not mid-run
        except ConfigError as exc:
            field = "inner" if exc.field == "attack" else "inner_params"
            raise ConfigError("attack", field, f"{self.inner}: {exc.field}: {exc.problem}" if field == "inner_params" else exc.problem) from None

    @cached_property
    def inner_attack(self) -> Attack:
        return build_attack(self.inner, parse_inner_params(self.inner_params))

    @property
    def vehicles_ahead(self) -> int:
        return self.inner_attack.vehicles_ahead

    @property
    def history_s(self) -> float:
        return max(self.inner_attack.history_s, self.on_s) + 1.0

    def burst_start_s(self, onset_s: float, time_s: float) -> float | None:
        """Start of the on-period containing time_s, or None in an off-period."""
        period = self.on_s + self.off_s
        k = math.floor((time_s - onset_s + 1e-9) / period)
        start = onset_s + k * period
        return start if time_s - start < self.on_s - 1e-9 else None

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        start = self.burst_start_s(onset.time_s, now.time_s)
        if start is None:
            return Perceived.truth(now)
        burst_onset = onset if start <= onset.time_s + 1e-9 else history.at(start)
        return self.inner_attack.perceive(now, history, burst_onset)
