"""`offset`: constant-offset falsification of the leader's reported position and speed.

Beyond the paper: VeReMi's constant position / speed offset attack; Eq. in the class docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks._v2x import received
from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class OffsetFalsification(Attack):
    """a(t) = f(theta, v, s + d_s, v_l + d_v - v).

    s~ = s + d_s, v~_l = v_l + d_v: the literature's constant offset attack.

    VeReMi's type 2 "constant position offset" and VeReMi extension's "constant speed offset"
    (van der Heijden et al. 2018; Kamel et al. 2020). A positive gap offset makes the leader
    look farther away than it is; a negative reported speed is floored at 0.
    """

    name = "offset"
    summary = "leader's reported position (gap) and speed shifted by constant offsets"
    equation = "a(t) = f(theta, v, s + d_s, v_l + d_v - v)"

    gap_offset_m: float = param(20.0, "m", "d_s, added to the true gap")
    speed_offset_mps: float = param(0.0, "m/s", "d_v, added to the true leader speed")

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        return received(now, now.gap_m + self.gap_offset_m, max(0.0, now.leader_speed_mps + self.speed_offset_mps))
