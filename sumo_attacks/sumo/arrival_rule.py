"""SUMO's approach to a vehicle's arrival (part of the junction rules of sumo/own_model.py): a vehicle
with an `arrivalSpeed` drives no faster than SUMO's free speed to that speed at its arrivalPos
(MSVehicle::planMoveInternal on the route's last edge: freeSpeed over the distance to arrivalPos
less one step at arrivalSpeed, at least NUMERICAL_EPS).

TraCI reports neither attribute: they are read from the vehicles, trips and flows of the files SUMO
loaded (sumo/loaded_inputs.py; a flow's vehicles are ID.0, ID.1, ...). An arrivalPos of "random"
(SUMO draws it) leaves the rule off for that vehicle, as does a vehicle added through TraCI
(vehicle.add: not in the files). Before, a commanded ACC car (its commanded steps keep SUMO's safe speed
off) drove through its arrival at full speed: `truth --command-truth` on a road of cars arriving at
0 and 5 m/s gave V_avg +13.9 % against plain SUMO (docs/porting.md).
"""

from __future__ import annotations

from sumo_attacks.core.approach import free_speed_mps
from sumo_attacks.sumo.loaded_inputs import Arrival, LoadedInputs

NUMERICAL_EPS = 0.001  # SUMO's floor of the arrival speed's approach [m/s]


class ArrivalRule:
    """The arrival speeds of one session's vehicles (read once from the loaded files)."""

    def __init__(self, session, decel, lane_length, inputs: LoadedInputs | None = None, free_speed=None):
        self._session = session
        # (vid, v, decel, dist, target, dt) -> SUMO's approach speed (sumo/update_method.py; default: the Euler update's)
        self._free_speed = free_speed or (lambda vid, *args: free_speed_mps(*args))
        self._decel = decel
        self._lane_length = lane_length
        self._inputs = inputs if inputs is not None else LoadedInputs(session)
        self._spec: dict[str, Arrival | None] = {}  # vehicle id -> its arrival

    @property
    def _api(self):
        return self._session._api

    def forget(self, vehicle_id: str) -> None:
        self._spec.pop(vehicle_id, None)

    def _spec_of(self, vehicle_id: str) -> Arrival | None:
        if vehicle_id in self._spec:
            return self._spec[vehicle_id]
        vehicles, flows = self._inputs.arrivals()
        spec = vehicles.get(vehicle_id)
        if spec is None and flows:
            flow, _, index = vehicle_id.rpartition(".")
            spec = flows.get(flow) if index.isdigit() else None
        self._spec[vehicle_id] = spec
        return spec

    def limit(self, vehicle_id: str, speed_mps: float, dt_s: float, lane: str, pos_m: float) -> float | None:
        """SUMO's highest next speed for the vehicle's arrival, or None (no arrivalSpeed, not ahead)."""
        spec = self._spec_of(vehicle_id)
        if spec is None:
            return None
        arrival_mps, arrival_pos_m = spec.speed_mps, spec.pos_m
        v = self._api.vehicle
        route = v.getRoute(vehicle_id)
        # MSBaseVehicle::calculateArrivalParams: on the arrivalEdge (a route index) or the last edge, its first lane's length
        last_edge = route[spec.edge_index] if spec.edge_index is not None and spec.edge_index < len(route) else route[-1]
        length_m = self._lane_length(f"{last_edge}_0")
        if spec.center:
            at_m = length_m / 2
        else:
            at_m = length_m if arrival_pos_m is None else (arrival_pos_m + length_m if arrival_pos_m < 0 else arrival_pos_m)
            at_m = min(max(at_m, 0.0), length_m)
        if not lane.startswith(":") and lane.rpartition("_")[0] == last_edge:
            distance_m = at_m - pos_m
        else:
            distance_m = v.getDrivingDistance(vehicle_id, last_edge, at_m)
            if distance_m < 0:  # not on the route ahead (SUMO's invalid distance)
                return None
        distance_m -= arrival_mps * dt_s
        return max(NUMERICAL_EPS, self._free_speed(vehicle_id, speed_mps, self._decel(vehicle_id), distance_m, arrival_mps, dt_s))
