"""`none`: no attack. The controller still drives the vehicle, on its true perception (the baseline)."""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks.base import Attack, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class NoAttack(Attack):
    """delta = 0 in every attack equation: a(t) = f(theta, v, s, dv)."""

    name = "none"
    summary = "no attack (baseline): vehicles stay under SUMO's own IDM"
    equation = "a(t) = f(theta, v, s, dv)"

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        return Perceived.truth(now)
