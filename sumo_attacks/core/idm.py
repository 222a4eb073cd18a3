"""The Intelligent Driver Model (Treiber, Hennecke and Helbing 2000), the paper's Eq. (IDM).

    f(theta, s, v, dv) = alpha * [1 - (v / v_d)^kappa - (s_hat(v, dv) / s)^2]
    s_hat(v, dv)       = eta + max(0, tau * v - v * dv / (2 * sqrt(alpha * beta)))

dv is the paper's relative speed v_leader - v, so a closing leader (dv < 0) widens the desired
gap. The dynamic term is floored at zero exactly as SUMO's MSCFModel_IDM does, so a vehicle
handed from SUMO's IDM to this one (and back) does not jump: tests/test_controller_sumo.py
shows the two agree to 1e-9 m/s on the ring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: gap used in place of a non-positive perceived gap (overlap), so the law stays finite
MIN_GAP_FOR_IDM_M = 1e-3


@dataclass(frozen=True)
class IdmParams:
    """theta = [alpha, beta, kappa, eta, tau, v_d] with units in the names."""

    accel_mps2: float  # alpha, maximum acceleration
    decel_mps2: float  # beta, comfortable deceleration
    delta: float  # kappa, acceleration exponent
    min_gap_m: float  # eta, minimum spacing
    tau_s: float  # tau, desired time gap
    desired_speed_mps: float  # v_d


def desired_gap_m(p: IdmParams, speed_mps: float, relative_speed_mps: float) -> float:
    """s_hat(v, dv): the gap the driver wants at speed v with relative speed dv = v_l - v."""
    dynamic = p.tau_s * speed_mps - speed_mps * relative_speed_mps / (2.0 * math.sqrt(p.accel_mps2 * p.decel_mps2))
    return p.min_gap_m + max(0.0, dynamic)


def idm_acceleration_mps2(p: IdmParams, speed_mps: float, gap_m: float, relative_speed_mps: float) -> float:
    """f(theta, s, v, dv). gap_m is bumper-to-bumper; math.inf means a free road."""
    free = 1.0 - (max(speed_mps, 0.0) / p.desired_speed_mps) ** p.delta
    if math.isinf(gap_m):
        return p.accel_mps2 * free
    gap = max(gap_m, MIN_GAP_FOR_IDM_M)
    return p.accel_mps2 * (free - (desired_gap_m(p, speed_mps, relative_speed_mps) / gap) ** 2)


def equilibrium_gap_m(p: IdmParams, speed_mps: float) -> float:
    """The gap at which f = 0 behind a leader at the same speed: s_hat(v, 0) / sqrt(1 - (v/v_d)^kappa)."""
    ratio = 1.0 - (speed_mps / p.desired_speed_mps) ** p.delta
    if ratio <= 0.0:
        return math.inf
    return desired_gap_m(p, speed_mps, 0.0) / math.sqrt(ratio)


def clamp(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)
