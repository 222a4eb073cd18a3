"""`pa`: Phantom Attack (paper, Section Methodology, Eq. PA)."""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class Phantom(Attack):
    """a_i(t) = f(theta, v, s_j, v_{j-1} - v_j).

    Vehicle i receives the messages meant for vehicle j, the `source_offset`-th vehicle ahead
    of it (the paper's experiment: its immediate predecessor); its own speed stays current.
    """

    name = "pa"
    summary = "vehicle i computes with vehicle j's gap and relative speed"
    equation = "a_i(t) = f(theta, v_i, s_j, v_{j-1} - v_j)"

    source_offset: int = param(1, "vehicles", "j = the source_offset-th vehicle ahead of i", minimum=1)

    @property
    def vehicles_ahead(self) -> int:
        return self.source_offset + 1

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        j = self.source_offset
        return Perceived(
            speed_mps=now.speed_mps,
            gap_m=now.gap_of(j),
            relative_speed_mps=now.ahead(j + 1).speed_mps - now.ahead(j).speed_mps,
        )
