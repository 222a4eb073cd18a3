"""An IDM car's own approach to the lanes ahead (part of sumo/own_model.py's junction rules).

MSVehicle::planMoveInternal asks the car-following model's freeSpeed for every lane ahead that it looks
at, with that lane's limit. The generic one (Krauss and the others: core/approach.py's free_speed_mps)
binds only where the car is faster than the limit, and brakes to reach it where the lane begins. IDM
has its own (MSCFModel_IDM::freeSpeed: core/approach.py's idm_free_speed_mps): it brakes as for a car
standing where the lane begins, from as far as SUMO looks (the first junction's lanes at any distance:
sumo/look_ahead.py), and within the secure gap for the limit it caps even a slower car at the limit. A
lone IDM car at 14 m/s slows 492 m before a 3.90 m/s turn; the generic approach left it 1.0 m/s faster
than plain SUMO's 38 m before it (tests/test_idm_approach_sumo.py). It binds a command that runs with
safe speed off (an attack that makes the car faster); under safe speed SUMO's own approach held already.
"""

from __future__ import annotations

from sumo_attacks.core.approach import idm_free_speed_mps
from sumo_attacks.sumo.loaded_inputs import number

IDM_MODELS = frozenset({"IDM"})  # IDMM adapts its headway (state): not modelled here
DEFAULT_DELTA = 4.0  # SUMO's IDM defaults (MSCFModel_IDM): the acceleration exponent,
DEFAULT_STEPPING_S = 0.25  # and the length of its sub-steps


class IdmApproach:
    """The IDM approach questions of one session's OwnModel (composition: it owns one)."""

    def __init__(self, session, model, vtype, accel, decel, speed_factor, allowed_speed, look_ahead):
        self._session = session
        self._model = model  # vehicle id -> its carFollowModel (sumo/vtype_models.py)
        self._vtype = vtype  # vType id -> its VTypeInfo, or None
        self._accel = accel  # vehicle id -> its accel (OwnModel's, cached)
        self._decel = decel  # vehicle id -> its decel (OwnModel's, cached)
        self._speed_factor = speed_factor  # vehicle id -> its speedFactor (OwnModel's, cached)
        self._allowed_speed = allowed_speed  # vehicle id -> its allowed speed on its lane (OwnModel's)
        self._look_ahead = look_ahead  # how far SUMO's model looks (sumo/look_ahead.py)
        # vehicle id -> (accel, decel, tau, delta, iterations) for an IDM car, None for any other
        self._params: dict[str, tuple[float, float, float, float, int] | None] = {}

    def forget(self, vehicle_id: str) -> None:
        self._params.pop(vehicle_id, None)

    def applies(self, vehicle_id: str, dt_s: float) -> bool:
        """Whether the vehicle's model is IDM (its approach is then this one's)."""
        return self._of(vehicle_id, dt_s) is not None

    def limit_ahead(self, vehicle_id: str, speed_mps: float, dt_s: float) -> float | None:
        """The IDM car's speed for the lanes ahead that SUMO's own model looks at in this step (the first
        junction's lanes and the lane after it at any distance: sumo/look_ahead.py), never below what its
        decel allows; None when none binds."""
        accel, decel, tau, delta, iterations = self._of(vehicle_id, dt_s)
        look_ahead = self._look_ahead
        lanes = look_ahead.lanes_looked_at(vehicle_id, speed_mps, accel, decel, dt_s)
        if not lanes:
            return None
        desired, lane_api = self._allowed_speed(vehicle_id), self._session._api.lane
        factor, top = self._speed_factor(vehicle_id), look_ahead.max_speed_mps(vehicle_id)
        floor = max(0.0, speed_mps - decel * dt_s)
        limit = None
        for lane, start_m in lanes:
            target = min(lane_api.getMaxSpeed(lane) * factor, top)
            got = idm_free_speed_mps(speed_mps, start_m, target, desired, accel, decel, tau, delta, iterations, dt_s)
            if got is not None:
                got = max(got, floor)
                limit = got if limit is None else min(limit, got)
        return limit

    def _of(self, vehicle_id: str, dt_s: float):
        if vehicle_id in self._params:
            return self._params[vehicle_id]
        got = None
        if self._model(vehicle_id) in IDM_MODELS:
            v = self._session._api.vehicle
            info = self._vtype(v.getTypeID(vehicle_id))
            attributes = info.attributes if info is not None else {}
            delta = _or(number(attributes.get("delta")), DEFAULT_DELTA)
            stepping = _or(number(attributes.get("stepping")), DEFAULT_STEPPING_S)
            iterations = max(1, int(dt_s / stepping + 0.5)) if stepping > 0 else 1
            got = (self._accel(vehicle_id), self._decel(vehicle_id), self._look_ahead.tau_s(vehicle_id), delta, iterations)
        self._params[vehicle_id] = got
        return got


def _or(value: float | None, default: float) -> float:
    return default if value is None else value
