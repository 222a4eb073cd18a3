"""`jamming`: every V2V message is lost while the vehicle is inside the jammed area; the last received is held.

Beyond the paper: ComFASE-style jamming as loss over an area (lane positions) and a time (the window); Eq. in the class docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sumo_attacks.attacks._v2v import message_of
from sumo_attacks.attacks._v2x import MESSAGE_MEMORY_S
from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class Jamming(Attack):
    """a(t) = f(theta, v, s~, v~_l - v, a~_l) with the last received message below.

    A message at t is lost iff x_start <= x(t) <= x_end (and t in the attack window);
    x~(t) = x(t_r), t_r the last instant the vehicle received (outside the area, or the onset).

    x is the vehicle's lane position (on the `platoon-cacc` road, its distance from the road's start).
    """

    name = "jamming"
    summary = "all V2V messages lost inside a position range during the window; last received held"
    equation = "lost(t) = x_start <= x(t) <= x_end; x~(t) = x(t_r)"

    start_m: float = param(0.0, "m", "x_start, where the jammed area begins", minimum=0.0)
    end_m: float = param(1.0e9, "m", "x_end, where it ends", minimum=0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.end_m < self.start_m:
            raise ConfigError("attack", "end_m", f"expected >= start_m ({self.start_m:g}), got {self.end_m!r}")

    needs_position = True

    @property
    def history_s(self) -> float:
        return MESSAGE_MEMORY_S

    def jammed(self, position_m: float) -> bool:
        return not math.isnan(position_m) and self.start_m <= position_m <= self.end_m

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        last = onset
        for p in history.since(onset.time_s - 1e-6):
            if not self.jammed(p.position_m):
                last = p
        return message_of(now, history, last)
