"""`packet_loss`: the leader's V2V messages are lost (Bernoulli or bursty Gilbert-Elliott); the last received is held.

Beyond the paper: the CACC literature's packet loss; Eq. in the class docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks._v2v import message_of
from sumo_attacks.attacks._v2x import MESSAGE_MEMORY_S, unit_uniform
from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class PacketLoss(Attack):
    """a(t) = f(theta, v, s~, v~_l - v, a~_l) with the last received message below.

    x~(t) = x(t_r), t_r the last instant whose message got through (s~ = s(t_r) - own travel since t_r).

    Bernoulli: each message is lost with probability q. Gilbert-Elliott: a two-state channel,
    good -> bad with probability p_gb and bad -> good with p_bg per message, losing with
    probability q_good / q_bad in each; it starts good at the onset. Draws from (seed, vehicle, t).
    """

    name = "packet_loss"
    summary = "leader's V2V messages lost (bernoulli or gilbert-elliott); last received held"
    equation = "x~(t) = x(t_r), t_r = last received; loss ~ Bernoulli(q) | Gilbert-Elliott(p_gb, p_bg, q_good, q_bad)"

    model: str = param("bernoulli", "", "the loss process", choices=("bernoulli", "gilbert-elliott"))
    loss_probability: float = param(0.5, "", "q (bernoulli)", minimum=0.0, maximum=1.0)
    p_good_to_bad: float = param(0.05, "", "p_gb per message (gilbert-elliott)", minimum=0.0, maximum=1.0)
    p_bad_to_good: float = param(0.2, "", "p_bg per message (gilbert-elliott)", minimum=0.0, maximum=1.0)
    loss_good: float = param(0.0, "", "q_good, loss probability in the good state", minimum=0.0, maximum=1.0)
    loss_bad: float = param(1.0, "", "q_bad, loss probability in the bad state", minimum=0.0, maximum=1.0)
    seed: int = param(0, "", "seed of the losses")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.model == "gilbert-elliott" and self.p_bad_to_good == 0.0 and self.p_good_to_bad > 0.0:
            raise ConfigError("attack", "p_bad_to_good", "expected > 0 (the channel would never recover)")

    @property
    def history_s(self) -> float:
        return MESSAGE_MEMORY_S

    def losses(self, vehicle_id: str, times_s) -> list[bool]:
        """Whether each message (at the given instants, in order) is lost."""
        out, bad = [], False
        for t in times_s:
            if self.model == "bernoulli":
                q = self.loss_probability
            else:
                u = unit_uniform(self.seed, vehicle_id, t, "ge-state")
                bad = (u >= self.p_bad_to_good) if bad else (u < self.p_good_to_bad)
                q = self.loss_bad if bad else self.loss_good
            out.append(unit_uniform(self.seed, vehicle_id, t, "loss") < q)
        return out

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        samples = list(history.since(onset.time_s - 1e-6))
        last = onset
        for p, lost in zip(samples, self.losses(now.chain[0].vehicle_id, [p.time_s for p in samples])):
            if not lost:
                last = p
        return message_of(now, history, last)
