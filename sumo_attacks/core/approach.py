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
