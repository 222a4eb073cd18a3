"""`random`: random falsification of the leader's reported position and/or speed, seeded.

Beyond the paper: VeReMi's random position / speed (offset) attacks; Eq. in the class docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks._v2x import FALSIFY, falsifies_position, falsifies_speed, received, unit_uniform
from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class RandomFalsification(Attack):
    """a(t) = f(theta, v, s~, v~_l - v) with s~, v~_l drawn anew in every message.

    Every message: s~ ~ U[0, S], v~_l ~ U[0, V] (absolute) or s + U[-ds, ds], v_l + U[-dv, dv] (offset).

    VeReMi's types 4 "random position" and 8 "random position offset" and VeReMi extension's
    "random speed" / "random speed offset" (van der Heijden et al. 2018; Kamel et al. 2020).
    The draws are fixed by (seed, vehicle, instant), so a run is reproducible and the attack
    holds no per-vehicle state.
    """

    name = "random"
    summary = "leader's reported position (gap) and/or speed random in every message (seeded)"
    equation = "a(t) = f(theta, v, U[0,S] | s + U[-ds,ds], U[0,V] - v | v_l + U[-dv,dv] - v)"

    falsify: str = param("both", "", "which message field is falsified", choices=FALSIFY)
    mode: str = param("absolute", "", "absolute: uniform values; offset: uniform noise on the truth", choices=("absolute", "offset"))
    max_gap_m: float = param(100.0, "m", "S, absolute mode: reported gap in [0, S]", minimum=0.0)
    max_speed_mps: float = param(40.0, "m/s", "V, absolute mode: reported leader speed in [0, V]", minimum=0.0)
    gap_spread_m: float = param(10.0, "m", "ds, offset mode: gap offset in [-ds, ds]", minimum=0.0)
    speed_spread_mps: float = param(5.0, "m/s", "dv, offset mode: speed offset in [-dv, dv]", minimum=0.0)
    seed: int = param(0, "", "seed of the draws")

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        vid, t = now.chain[0].vehicle_id, now.time_s
        gap, speed = now.gap_m, now.leader_speed_mps
        if falsifies_position(self.falsify):
            u = unit_uniform(self.seed, vid, t, "gap")
            gap = u * self.max_gap_m if self.mode == "absolute" else max(0.0, gap + (2.0 * u - 1.0) * self.gap_spread_m)
        if falsifies_speed(self.falsify):
            u = unit_uniform(self.seed, vid, t, "speed")
            speed = u * self.max_speed_mps if self.mode == "absolute" else max(0.0, speed + (2.0 * u - 1.0) * self.speed_spread_mps)
        return received(now, gap, speed)
