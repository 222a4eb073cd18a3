"""`eventual_stop`: the leader's messages report that it stops (or brakes to a stop).

Beyond the paper: VeReMi's eventual stop attack; Eq. in the class docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks._v2x import MESSAGE_MEMORY_S, own_travel_m, received
from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class EventualStop(Attack):
    """a(t) = f(theta, v, s~, v~_l - v) with the fake stopping leader below.

    From the onset t~ the leader reports x~_l(t) = x_l(t~) + X(t - t~), v~_l = max(0, v_l(t~) - b (t - t~)).

    VeReMi's type 16 "eventual stop" (van der Heijden et al. 2018): the sender behaves normally,
    then transmits a stopped position with speed 0 (b = 0, X = 0). With b > 0 the fake leader
    brakes at b to a stop (X its braking distance so far). The gap the victim derives is the
    fake position minus its own: s~ = s(t~) + X(t - t~) - (own travel since t~).
    """

    name = "eventual_stop"
    summary = "leader reports a stop at the onset position (or braking to 0 at decel_mps2)"
    equation = "a(t) = f(theta, v, s(t~) + X(t-t~) - int v, max(0, v_l(t~) - b(t-t~)) - v)"

    decel_mps2: float = param(0.0, "m/s^2", "b, the fake leader's braking (0: stopped at once)", minimum=0.0)

    @property
    def history_s(self) -> float:
        return MESSAGE_MEMORY_S

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        elapsed = max(0.0, now.time_s - onset.time_s)
        v0 = onset.leader_speed_mps
        if self.decel_mps2 > 0.0:
            braking = min(elapsed, v0 / self.decel_mps2)
            fake_travel = v0 * braking - 0.5 * self.decel_mps2 * braking**2
            fake_speed = v0 - self.decel_mps2 * braking
        else:
            fake_travel, fake_speed = 0.0, 0.0
        gap = onset.gap_m + fake_travel - own_travel_m(history, onset.time_s)
        return received(now, gap, fake_speed)
