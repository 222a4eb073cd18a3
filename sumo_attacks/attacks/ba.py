"""`ba`: Blinding Attack (paper, Section Methodology, Eq. BA and Eq. (eq:BA))."""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import attrgetter

from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception

_GAP_M = attrgetter("gap_m")


@register
@dataclass(frozen=True)
class Blinding(Attack):
    """a(t) = f(theta, v, s~, v_j - v_i), s~ = min(sum_{z=0..p} s_{i-z}, phi).

    p vehicles ahead are hidden; j is the (p+1)-th vehicle ahead. The paper's sum adds the
    gaps only; `include_lengths` also adds the hidden vehicles' lengths (the true distance).
    """

    name = "ba"
    summary = "p vehicles ahead hidden: gap = capped sum of gaps, relative speed to the (p+1)-th"
    equation = "a(t) = f(theta, v, min(sum_{z=0..p} s_{i-z}, phi), v_j - v_i)"

    hidden: int = param(2, "vehicles", "p, the number of hidden vehicles ahead", minimum=0)
    max_gap_m: float = param(50.0, "m", "phi, the cap on the perceived gap", minimum=0.0)
    include_lengths: bool = param(False, "", "add the hidden vehicles' lengths to the perceived gap")

    @property
    def vehicles_ahead(self) -> int:
        return self.hidden + 1

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        p = self.hidden
        chain = now.chain  # read directly (now.gap_of(z), now.ahead(z)): every step of every attacked vehicle
        n = len(chain)
        if n > p:
            total_m = sum(map(_GAP_M, chain[:p + 1]))
        else:  # gap_of past the end of the chain: inf
            total_m = sum([*map(_GAP_M, chain), *([math.inf] * (p + 1 - n))])
        if self.include_lengths:
            total_m += sum(chain[min(z, n - 1)].length_m for z in range(1, p + 1))
        s_tilde = min(total_m, self.max_gap_m)
        v = chain[0].speed_mps
        v_j = chain[min(p + 1, n - 1)].speed_mps
        return Perceived(v, s_tilde, v_j - v)  # (speed_mps, gap_m, relative_speed_mps)
