"""`ma`: Mixed Attack, DPDA + PA (paper, Section Methodology, Eq. MA)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class Mixed(Attack):
    """a_i(t) = f(theta, v(t), s_j(floor(t-m)), v_{j-1}(floor(t-m)) - v_j(floor(t-m))).

    Vehicle j's messages (PA), as they were at the whole second floor(t - m) (DPDA); the
    vehicle's own speed stays current.
    """

    name = "ma"
    summary = "PA's source substitution on DPDA's delayed messages"
    equation = "a_i(t) = f(theta, v_i(t), s_j(floor(t-m)), v_{j-1}(floor(t-m)) - v_j(floor(t-m)))"

    delay_s: float = param(9.0, "s", "m, the delay (paper: 9)", minimum=0.0)
    source_offset: int = param(1, "vehicles", "j = the source_offset-th vehicle ahead of i", minimum=1)

    @property
    def vehicles_ahead(self) -> int:
        return self.source_offset + 1

    @property
    def history_s(self) -> float:
        return self.delay_s + 1.0

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        past = history.at(math.floor(now.time_s - self.delay_s))
        j = self.source_offset
        return Perceived(
            speed_mps=now.speed_mps,
            gap_m=past.gap_of(j),
            relative_speed_mps=past.ahead(j + 1).speed_mps - past.ahead(j).speed_mps,
        )
