"""`dpda`: Discretized Packet-Dropping Attack (paper, Section Methodology, Eq. DPDA)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class DiscretizedPacketDropping(Attack):
    """a(t) = f(theta, v(t), s(floor(t - m)), dv(floor(t - m))).

    Spacing and relative speed are the ones received at the whole second floor(t - m); the
    vehicle's own speed stays current.
    """

    name = "dpda"
    summary = "spacing and relative speed frozen at the whole second floor(t - m)"
    equation = "a(t) = f(theta, v(t), s(floor(t-m)), dv(floor(t-m)))"

    delay_s: float = param(6.0, "s", "m, the delay (paper: 6, 8, 9)", minimum=0.0)

    @property
    def history_s(self) -> float:
        return self.delay_s + 1.0

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        past = history.at(math.floor(now.time_s - self.delay_s))
        return Perceived(
            speed_mps=now.speed_mps,
            gap_m=past.gap_m,
            relative_speed_mps=past.leader_speed_mps - past.speed_mps,
        )
