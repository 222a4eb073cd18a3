"""`replay`: the leader's messages of replay_s seconds ago are replayed in place of the current ones.

Beyond the paper: the VeReMi extension's data replay attack; Eq. in the class docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks._v2x import own_travel_m, received
from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class Replay(Attack):
    """a(t) = f(theta, v, s(t - r) - int_{t-r}^{t} v, v_l(t - r) - v).

    x~_l(t) = x_l(t - r), v~_l(t) = v_l(t - r): the old message, taken as current.

    VeReMi extension's "data replay" (Kamel et al. 2020). Unlike DPDA (the whole perception
    delayed), the victim's own position is current, so the derived gap is
    s~ = s(t - r) - (own travel in (t - r, t]).
    """

    name = "replay"
    summary = "leader's position and speed as sent replay_s ago, own position current"
    equation = "a(t) = f(theta, v, s(t-r) - int_{t-r}^{t} v, v_l(t-r) - v)"

    replay_s: float = param(5.0, "s", "r, the age of the replayed messages", minimum=0.0)

    @property
    def history_s(self) -> float:
        return self.replay_s + 1.0

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        past = history.at(now.time_s - self.replay_s)
        return received(now, past.gap_m - own_travel_m(history, past.time_s), past.leader_speed_mps)
