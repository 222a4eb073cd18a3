"""SUMO's approach speed to a lower speed limit ahead (pure): how fast a vehicle may drive now so
that braking with its decel it reaches `target_mps` where the slower lane (a turn, a ramp) begins.

This is SUMO's MSCFModel::freeSpeed for the default semi-implicit Euler update (src/microsim/cfmodels/
MSCFModel.cpp): braking for y steps covers g = (y^2 + y) b / 2 + y v, with b = decel dt^2 and
v = target dt; SUMO's MSVehicle::planMove takes max(freeSpeed, v - decel dt) for every lane ahead.
"""

from __future__ import annotations

import math


def free_speed_mps(speed_mps: float, decel_mps2: float, dist_m: float, target_mps: float, dt_s: float) -> float:
    """The highest speed for the next step that still reaches target_mps after dist_m [m] braking at decel_mps2."""
    del speed_mps  # SUMO's formula does not depend on the current speed (kept for the call's readability)
    v = target_mps * dt_s
    if dist_m < v:
        return target_mps
    b = decel_mps2 * dt_s * dt_s
    y = max(0.0, ((math.sqrt((b + 2.0 * v) ** 2 + 8.0 * b * dist_m) - b) * 0.5 - v) / b)
    y_full = math.floor(y)
    exact_gap = (y_full * y_full + y_full) * 0.5 * b + y_full * v + (v if y > y_full else 0.0)
    return max(0.0, dist_m - exact_gap) / (y_full + 1) / dt_s + y_full * decel_mps2 * dt_s + target_mps


NUMERICAL_EPS_M = 0.001  # SUMO's NUMERICAL_EPS, taken off the distance by its ballistic freeSpeed


def free_speed_ballistic_mps(speed_mps: float, decel_mps2: float, dist_m: float, target_mps: float, dt_s: float,
                             action_s: float) -> float:
    """MSCFModel::freeSpeed for the ballistic update: the speed vN to reach at the end of the vehicle's
    action step (action_s) such that braking at decel_mps2 afterwards gives target_mps at dist_m, and
    the speed of the next step on the way there (the acceleration spread over the action step)."""
    v0, d = speed_mps, dist_m - NUMERICAL_EPS_M
    if 0.5 * (v0 + target_mps) * action_s >= d:
        v_n = target_mps
    else:
        q = (action_s * v0 - 2.0 * d) * decel_mps2 - target_mps * target_mps
        p = 0.5 * decel_mps2 * action_s
        v_n = -p + math.sqrt(p * p - q)
    return v0 + dt_s * (v_n - v0) / action_s


def idm_free_speed_mps(speed_mps: float, seen_m: float, target_mps: float, desired_mps: float, accel_mps2: float,
                       decel_mps2: float, tau_s: float, delta: float, iterations: int, dt_s: float) -> float | None:
    """SUMO's IDM approach to a lane ahead whose limit is target_mps, seen_m ahead (MSCFModel_IDM::freeSpeed):
    slower than the limit, it drives its own free speed (None: no limit from this lane) unless closer than the
    secure gap for the limit (target_mps tau + target_mps^2 / (2 sqrt(accel decel))), where it is capped at the
    limit; faster, it brakes as for a standing obstacle at max(seen, secure gap), toward its desired speed on
    its own lane (desired_mps), and is capped at the limit inside the secure gap."""
    two_sqrt_ab = 2.0 * math.sqrt(accel_mps2 * decel_mps2)
    secure_gap_m = max(0.0, target_mps * tau_s + target_mps * target_mps / two_sqrt_ab)
    if speed_mps <= target_mps:
        return target_mps if seen_m < secure_gap_m else None
    v = idm_speed_mps(speed_mps, max(seen_m, secure_gap_m), 0.0, desired_mps, accel_mps2, two_sqrt_ab, tau_s, delta,
                      iterations, dt_s)
    return min(v, target_mps) if seen_m < secure_gap_m else v


def idm_speed_mps(speed_mps: float, gap_m: float, leader_mps: float, desired_mps: float, accel_mps2: float,
                  two_sqrt_ab: float, tau_s: float, delta: float, iterations: int, dt_s: float) -> float:
    """SUMO's IDM speed after one step (MSCFModel_IDM::_v without the minGap): the step in `iterations` parts,
    the leader at a constant speed, the gap shrinking by what the vehicle gains on it in each part."""
    v, gap = speed_mps, gap_m
    for _ in range(iterations):
        s_star = max(0.0, v * tau_s + v * (v - leader_mps) / two_sqrt_ab)
        gap = max(NUMERICAL_EPS_M, gap)
        acc = accel_mps2 * (1.0 - (v / max(NUMERICAL_EPS_M, desired_mps)) ** delta - (s_star * s_star) / (gap * gap))
        v = max(0.0, v + acc * dt_s / iterations)
        gap -= max(0.0, (v - leader_mps) * dt_s / iterations)
    return max(0.0, v)
