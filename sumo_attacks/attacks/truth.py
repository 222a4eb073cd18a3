"""`truth`: the control run (the paper's attack-free law, Eq. IDM, with delta = 0). The vehicles are
taken over and receive their true perception. On the ring (the paper's IDM law) every step is
commanded; with a vehicle's own model (a user's network) a truthful step is SUMO's own, so the run
is plain SUMO, and `--command-truth` sends it through the whole control path (perceive, command,
hand back): what the commanding alone does (docs/porting.md: step one of porting)."""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks.base import Attack, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class Truth(Attack):
    """delta = 0, but the plug-in commands the vehicle: a(t) = f(theta, v, s, dv) through setSpeed."""

    name = "truth"
    summary = "control run: taken over, fed the truth (compare every attack with it)"
    equation = "a(t) = f(theta, v, s, dv), commanded by the plug-in"

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        return Perceived.truth(now)
