"""Krauss's dawdling (pure): the random slow-down SUMO applies to a Krauss vehicle's next speed.

SUMO dawdles inside its own speed update (MSCFModel_Krauss::patchSpeedBeforeLC, called from
MSCFModel::finalizeSpeed, semi-implicit Euler update): the planned speed v_max (the safe speed,
the speed cap and the acceleration bound, whichever is lowest) is reduced by a random amount,

    Krauss, KraussPS:  v' = v_max - dt sigma u (v_max if v_max < accel else accel)
    KraussOrig1:       v' = v_max - dt sigma u accel

with u uniform in [0, 1) (SUMO compares the speed in m/s with accel in m/s^2 as plain numbers),
floored at 0 and at v_min = min(max(0, v - decel dt), v_max), where v is
the current speed. A vehicle commanded through setSpeed is not dawdled by SUMO (measured:
docs/porting.md), so the controller applies this to the command of a vehicle whose own model
dawdles (sumo_attacks/sumo/dawdling.py). Only sigmaStep = the step length (SUMO's
default) is modelled.
"""

from __future__ import annotations

#: the car-following models that dawdle this way (SUMO's default model is Krauss)
DAWDLING_MODELS = frozenset({"Krauss", "KraussPS", "KraussOrig1"})


def dawdled_speed_mps(model: str, speed_mps: float, planned_mps: float, sigma: float, accel_mps2: float,
                      decel_mps2: float, dt_s: float, u: float) -> float:
    """The speed a `model` vehicle at speed_mps drives next when it planned planned_mps, for the
    uniform draw u in [0, 1) (planned_mps itself for a model that does not dawdle or sigma 0)."""
    if model not in DAWDLING_MODELS or sigma <= 0.0:
        return planned_mps
    scale_mps2 = accel_mps2 if model == "KraussOrig1" or planned_mps >= accel_mps2 else planned_mps
    reduced_mps = max(0.0, planned_mps - dt_s * sigma * scale_mps2 * u)
    v_min = min(max(0.0, speed_mps - decel_mps2 * dt_s), planned_mps)
    return max(v_min, reduced_mps)
