"""`dos`: the leader's messages are dropped after the onset; the last received one is held (DoS).

Beyond the paper: denial of service with the last message held; Eq. in the class docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks._v2x import MESSAGE_MEMORY_S, received, unit_uniform
from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class DenialOfService(Attack):
    """a(t) = f(theta, v, s~, v_l(t_r) - v) with s~ from the last received message below.

    Messages after t~ are lost (each with probability q, seeded); the ACC holds the last one, at t_r.

    The jamming / denial-of-service attack of the V2X misbehavior literature (VeReMi extension's
    DoS family, Kamel et al. 2020; packet loss in platoons). `hold` says what the ACC does with
    the held message: "message" keeps the leader's last position and speed (the derived gap
    shrinks as the victim drives: s~ = s(t_r) - own travel since t_r), "extrapolate" dead-reckons
    the leader at its last speed, "input" freezes the ACC inputs s and v_l themselves.
    """

    name = "dos"
    summary = "leader's messages lost after onset (probability loss_probability); last received held"
    equation = "a(t) = f(theta, v, s(t_r) [+ v_l(t_r)(t-t_r)] - int_{t_r}^{t} v, v_l(t_r) - v)"

    loss_probability: float = param(1.0, "", "q, the chance that each message after the onset is lost", minimum=0.0)
    hold: str = param("message", "", "what the ACC does with the last message", choices=("message", "extrapolate", "input"))
    seed: int = param(0, "", "seed of the losses (q < 1)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.loss_probability > 1.0:
            raise ConfigError("attack", "loss_probability", f"expected a probability in [0, 1], got {self.loss_probability!r}")

    @property
    def history_s(self) -> float:
        return MESSAGE_MEMORY_S

    def lost(self, vehicle_id: str, time_s: float) -> bool:
        return self.loss_probability >= 1.0 or unit_uniform(self.seed, vehicle_id, time_s, "loss") < self.loss_probability

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        vid = now.chain[0].vehicle_id
        last, travel, previous = onset, 0.0, onset.time_s
        for p in history.since(onset.time_s):
            if not self.lost(vid, p.time_s):
                last, travel = p, 0.0
            else:
                travel += p.speed_mps * (p.time_s - previous)
            previous = p.time_s
        if last.time_s >= now.time_s:
            return Perceived.truth(now)
        if self.hold == "input":
            return received(now, last.gap_m, last.leader_speed_mps)
        ahead = last.leader_speed_mps * (now.time_s - last.time_s) if self.hold == "extrapolate" else 0.0
        return received(now, last.gap_m + ahead - travel, last.leader_speed_mps)
