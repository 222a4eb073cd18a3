"""`accel_falsification`: the leader's V2V acceleration falsified (offset, scaling, sign flip).

Beyond the paper: the CACC literature's acceleration falsification; Eq. in the class docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks._v2v import leader_accel_at
from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class AccelFalsification(Attack):
    """a(t) = f(theta, v, s, v_l - v, a~_l) with

    a~_l = a_l + d_a (offset), k a_l (scale) or -a_l (flip); gap and leader speed are true.

    Acts on a CACC law that feeds the leader's acceleration forward (the `platoon-cacc`
    scenario's leader_accel_feedforward); an ACC/IDM law does not read it.
    """

    name = "accel_falsification"
    summary = "leader's V2V acceleration shifted, scaled or sign-flipped (CACC)"
    equation = "a~_l = a_l + d_a | k a_l | -a_l"

    mode: str = param("offset", "", "how the acceleration is falsified", choices=("offset", "scale", "flip"))
    offset_mps2: float = param(2.0, "m/s^2", "d_a, added to the true acceleration (mode offset)")
    factor: float = param(2.0, "", "k, multiplying the true acceleration (mode scale)")

    @property
    def history_s(self) -> float:
        return 1.0

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        a = leader_accel_at(history, now)
        falsified = a + self.offset_mps2 if self.mode == "offset" else self.factor * a if self.mode == "scale" else -a
        return Perceived(now.speed_mps, now.gap_m, now.leader_speed_mps - now.speed_mps, leader_accel_mps2=falsified)
