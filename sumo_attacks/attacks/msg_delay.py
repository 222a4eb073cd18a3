"""`msg_delay`: every V2V message of the leader arrives late, by a seeded random delay.

Beyond the paper: the CACC literature's communication delay (ComFASE's delay attack); Eq. below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sumo_attacks.attacks._v2v import message_of
from sumo_attacks.attacks._v2x import unit_uniform
from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class MessageDelay(Attack):
    """a(t) = f(theta, v, s~, v~_l - v, a~_l) with the delayed message below.

    At t the vehicle acts on the message sent at t - d(t): v~_l = v_l(t - d), a~_l = a_l(t - d),
    s~ = s(t - d) - own travel over [t - d, t].

    d(t) = d_0 (constant), d_0 + U(0, w) (uniform) or d_0 + Exp(mean w) (exponential), drawn per
    instant from (seed, vehicle, t); never reaching before the onset.
    """

    name = "msg_delay"
    summary = "leader's V2V messages delayed by d_0 plus a seeded random part"
    equation = "x~(t) = x(t - d(t)), d = d_0 + {0 | U(0,w) | Exp(w)}"

    delay_s: float = param(0.5, "s", "d_0, the fixed part of the delay", minimum=0.0)
    distribution: str = param("constant", "", "the random part", choices=("constant", "uniform", "exponential"))
    spread_s: float = param(0.2, "s", "w: the width (uniform) or mean (exponential) of the random part", minimum=0.0)
    seed: int = param(0, "", "seed of the delays")

    @property
    def history_s(self) -> float:
        return self.delay_s + 20.0 * self.spread_s + 1.0

    def delay_at(self, vehicle_id: str, time_s: float) -> float:
        if self.distribution == "constant":
            return self.delay_s
        u = unit_uniform(self.seed, vehicle_id, time_s, "delay")
        extra = u * self.spread_s if self.distribution == "uniform" else -self.spread_s * math.log(1.0 - u)
        return self.delay_s + extra

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        d = self.delay_at(now.chain[0].vehicle_id, now.time_s)
        sent = history.at(max(onset.time_s, now.time_s - d))
        return message_of(now, history, sent)
