"""SUMO's approach to a vehicle's arrival (part of the junction rules of sumo/own_model.py): a vehicle
with an `arrivalSpeed` drives no faster than SUMO's free speed to that speed at its arrivalPos
(MSVehicle::planMoveInternal on the route's last edge: freeSpeed over the distance to arrivalPos
less one step at arrivalSpeed, at least NUMERICAL_EPS).

TraCI reports neither attribute: they are read from the vehicles, trips and flows of the files SUMO
loaded (a flow's vehicles are ID.0, ID.1, ...). An arrivalPos of "random" (SUMO draws it) leaves the
rule off for that vehicle. Before, a commanded ACC car (its commanded steps keep SUMO's safe speed
off) drove through its arrival at full speed: `truth --command-truth` on a road of cars arriving at
0 and 5 m/s gave V_avg +13.9 % against plain SUMO (docs/porting.md).
"""

from __future__ import annotations

from pathlib import Path

from sumo_attacks.core.approach import free_speed_mps

NUMERICAL_EPS = 0.001  # SUMO's floor of the arrival speed's approach [m/s]


def _number(text: str | None) -> float | None:
    try:
        return float(text) if text is not None else None
    except ValueError:
        return None


class ArrivalRule:
    """The arrival speeds of one session's vehicles (read once from the loaded files)."""

    def __init__(self, session, decel, lane_length):
        self._session = session
        self._decel = decel
        self._lane_length = lane_length
        self._entries: tuple[dict, dict] | None = None  # (vehicle id -> spec, flow id -> spec)
        self._spec: dict[str, tuple[float, float | None] | None] = {}  # vehicle id -> (arrivalSpeed, arrivalPos)

    @property
    def _api(self):
        return self._session._api

    def forget(self, vehicle_id: str) -> None:
        self._spec.pop(vehicle_id, None)

    def _read(self) -> tuple[dict, dict]:
        if self._entries is not None:
            return self._entries
        from sumo_attacks.sumo.xmlsafe import iter_elements

        vehicles: dict = {}
        flows: dict = {}
        try:
            files = [Path(f) for option in ("route-files", "additional-files")
                     for f in self._api.simulation.getOption(option).split(",") if f.strip()]
            for path in files:
                for element in iter_elements(path, ("vehicle", "trip", "flow")):
                    speed = _number(element.get("arrivalSpeed"))
                    if speed is None or speed < 0:
                        continue
                    pos_text = element.get("arrivalPos")
                    pos = _number(pos_text)
                    if pos_text not in (None, "max") and pos is None:
                        continue  # drawn by SUMO ("random"): not known here
                    (flows if element.tag == "flow" else vehicles)[element.get("id", "")] = (speed, pos)
        except Exception:  # noqa: BLE001 - an older SUMO, a file gone or unreadable: the rule stays off
            vehicles, flows = {}, {}
        self._entries = (vehicles, flows)
        return self._entries

    def _spec_of(self, vehicle_id: str) -> tuple[float, float | None] | None:
        if vehicle_id in self._spec:
            return self._spec[vehicle_id]
        vehicles, flows = self._read()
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
        arrival_mps, arrival_pos_m = spec
        v = self._api.vehicle
        last_edge = v.getRoute(vehicle_id)[-1]
        length_m = self._lane_length(f"{last_edge}_0")
        at_m = length_m if arrival_pos_m is None else (arrival_pos_m + length_m if arrival_pos_m < 0 else arrival_pos_m)
        at_m = min(max(at_m, 0.0), length_m)
        if not lane.startswith(":") and lane.rpartition("_")[0] == last_edge:
            distance_m = at_m - pos_m
        else:
            distance_m = v.getDrivingDistance(vehicle_id, last_edge, at_m)
            if distance_m < 0:  # not on the route ahead (SUMO's invalid distance)
                return None
        distance_m -= arrival_mps * dt_s
        return max(NUMERICAL_EPS, free_speed_mps(speed_mps, self._decel(vehicle_id), distance_m, arrival_mps, dt_s))
