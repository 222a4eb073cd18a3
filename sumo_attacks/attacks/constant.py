"""`constant`: constant falsification of the leader's reported position and/or speed.

Beyond the paper: VeReMi's constant position / constant speed attack; Eq. in the class docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks._v2x import FALSIFY, falsifies_position, falsifies_speed, received
from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class ConstantFalsification(Attack):
    """a(t) = f(theta, v, c_s, c_v - v) with s~ = c_s (position) and/or v~_l = c_v (speed).

    s~ = c_s (position), v~_l = c_v (speed): the misbehavior-detection literature's constant attack.

    VeReMi's type 1 "constant position" and VeReMi extension's "constant speed" (van der Heijden
    et al. 2018; Kamel et al. 2020), projected on car-following: on a single lane the leader's
    position matters only through the gap it implies, so a constant position attack here reports
    the gap `gap_m` whatever the true spacing is.
    """

    name = "constant"
    summary = "leader's reported position (gap) and/or speed replaced by constants"
    equation = "a(t) = f(theta, v, c_s | s, c_v - v | v_l - v)"

    falsify: str = param("position", "", "which message field is falsified", choices=FALSIFY)
    gap_m: float = param(50.0, "m", "c_s, the reported gap", minimum=0.0)
    leader_speed_mps: float = param(30.0, "m/s", "c_v, the reported leader speed", minimum=0.0)

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        gap = self.gap_m if falsifies_position(self.falsify) else now.gap_m
        speed = self.leader_speed_mps if falsifies_speed(self.falsify) else now.leader_speed_mps
        return received(now, gap, speed)
