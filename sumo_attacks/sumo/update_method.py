"""Which position update SUMO runs, and its approach speed to a slower lane or a stop ahead under it.

SUMO runs the semi-implicit Euler update unless `--step-method.ballistic` is set, and it also switches
to the ballistic update by itself (once, for the whole simulation) when a `--default.action-step-length`
is given, or when a vehicle of a vType whose actionStepLength differs from the step is built, unless
`--step-method.ballistic` was given explicitly (MSVehicleType::check: "Action step length ... but
step-method.ballistic was not set. Setting it now"); `getOption("step-method.ballistic")` still says
false then. So the update is read from the options and from the loaded vTypes' action step lengths
(TraCI's vehicletype domain; a loaded vType no vehicle uses is counted too).

Under the ballistic update SUMO's freeSpeed (core/approach.py) plans for the end of the vehicle's action
step and spreads the change over it: a commanded car with actionStepLength 1 s at 0.25 s steps that
took the Euler formula's speed braked to a turn's speed in one step and kept that deceleration for the
rest of its action step (measured on a 3x3 two-lane light grid: 2547 samples beyond its decel against
plain SUMO's 12, targeted V_avg -4.0 %; tests/test_update_method_sumo.py).
"""

from __future__ import annotations

from sumo_attacks.core.approach import free_speed_ballistic_mps, free_speed_mps
from sumo_attacks.sumo.options import is_true

TIME_TOLERANCE_S = 1e-9  # [s] SUMO keeps whole milliseconds


class UpdateMethod:
    """The update method of one session's simulation (one per session)."""

    def __init__(self, session):
        self._session = session
        self._ballistic = False  # once True, for good (SUMO never switches back)
        self._types_seen = -1  # vehicletype.getIDCount() at the last look (a new vType may switch it)
        self._action_step_s: dict[str, float] = {}  # vehicle id -> its actionStepLength

    def forget(self, vehicle_id: str) -> None:
        self._action_step_s.pop(vehicle_id, None)

    def action_step_s(self, vehicle_id: str) -> float:
        """The vehicle's actionStepLength (read once)."""
        got = self._action_step_s.get(vehicle_id)
        if got is None:
            got = self._action_step_s[vehicle_id] = self._session._api.vehicle.getActionStepLength(vehicle_id)
        return got

    def toward_cap(self, vehicle_id: str, speed_mps: float, cap_mps: float, dt_s: float) -> float:
        """The highest speed of the next step under the speed cap cap_mps (the lane's limit for the vehicle):
        the cap itself, or, for a vehicle whose actionStepLength is longer than the step, the speed of the
        acceleration that reaches the cap at the end of its action step and is kept until then
        (MSCFModel::finalizeSpeed's aMax; a commanded car that took the cap at once overshot plain SUMO's
        speed by 0.27 m/s within one action step)."""
        action_s = self.action_step_s(vehicle_id)
        if action_s <= dt_s + TIME_TOLERANCE_S:
            return cap_mps
        return speed_mps + dt_s * (cap_mps - speed_mps) / action_s

    def ballistic(self) -> bool:
        if self._ballistic:
            return True
        api = self._session._api
        count = api.vehicletype.getIDCount()
        if count != self._types_seen:
            self._types_seen = count
            self._ballistic = self._switched_on(api)
        return self._ballistic

    def _switched_on(self, api) -> bool:
        if is_true(str(api.simulation.getOption("step-method.ballistic"))):
            return True
        try:
            default_action_s = float(api.simulation.getOption("default.action-step-length"))
        except (TypeError, ValueError):
            default_action_s = 0.0
        if default_action_s > 0.0:
            return True
        types = api.vehicletype
        ids = types.getIDList()
        step_s = self._session.step_length_s if ids else 0.0
        return any(abs(types.getActionStepLength(t) - step_s) > TIME_TOLERANCE_S for t in ids)

    def free_speed(self, vehicle_id: str, speed_mps: float, decel_mps2: float, dist_m: float, target_mps: float,
                   dt_s: float) -> float:
        """SUMO's approach speed for the next step (MSCFModel::freeSpeed) under the update it runs."""
        if not self.ballistic():
            return free_speed_mps(speed_mps, decel_mps2, dist_m, target_mps, dt_s)
        action_s = self.action_step_s(vehicle_id)
        return free_speed_ballistic_mps(speed_mps, decel_mps2, dist_m, target_mps, dt_s, action_s)
