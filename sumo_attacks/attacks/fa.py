"""`fa`: Fixed-Speed Attack (paper, Section Methodology, Eq. FA)."""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class FixedSpeed(Attack):
    """a(t) = f(theta, v(t~), s, dv), t~ the attack's onset.

    mode "equation" (default) is the paper's equation: the IDM's own-speed input is frozen at
    v(t~) while s and dv stay live. mode "hold" is the paper's prose: the vehicle is made to
    hold v(t~) physically, whatever its ACC would do.
    """

    name = "fa"
    summary = "own-speed input frozen at v(t~), the speed at attack onset"
    equation = "a(t) = f(theta, v(t~), s, dv)"

    mode: str = param("equation", "", "equation: IDM input frozen; hold: speed held", choices=("equation", "hold"))

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        v_onset = onset.speed_mps
        if self.mode == "hold":
            return Perceived(now.speed_mps, now.gap_m, now.leader_speed_mps - now.speed_mps, forced_speed_mps=v_onset)
        return Perceived(
            speed_mps=v_onset,
            gap_m=now.gap_m,
            relative_speed_mps=now.leader_speed_mps - now.speed_mps,
        )
