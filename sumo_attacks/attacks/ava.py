"""`ava`: Angular Velocity Attack (paper, Section Methodology, Eq. (AVA-eq))."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sumo_attacks.attacks.base import Attack, param, register
from sumo_attacks.core.perception import History, Perceived, Perception


@register
@dataclass(frozen=True)
class AngularVelocity(Attack):
    """a(t) = f(theta, v * G(phi), s, dv), phi(t) = omega * (t - t_on).

    G = 1 + k sin(phi) is the paper's experiment (k = 0.002); G = sin(phi) and G = cos(phi) are
    the forms of its equation.
    """

    name = "ava"
    summary = "own-speed input scaled by G(phi): 1 + k sin(phi), sin(phi) or cos(phi)"
    equation = "a(t) = f(theta, v * G(phi(t)), s, dv)"

    k: float = param(0.002, "", "interference coefficient of G = 1 + k sin(phi)")
    omega_radps: float = param(1.0, "rad/s", "angular rate of the induced heading deviation")
    form: str = param("1+ksin", "", "G(phi)", choices=("1+ksin", "sin", "cos"))

    def gain(self, phi_rad: float) -> float:
        if self.form == "sin":
            return math.sin(phi_rad)
        if self.form == "cos":
            return math.cos(phi_rad)
        return 1.0 + self.k * math.sin(phi_rad)

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        phi = self.omega_radps * (now.time_s - onset.time_s)
        return Perceived(
            speed_mps=now.speed_mps * self.gain(phi),
            gap_m=now.gap_m,
            relative_speed_mps=now.leader_speed_mps - now.speed_mps,
        )
