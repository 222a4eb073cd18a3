"""Where in a parking area SUMO stops a vehicle (part of sumo/stop_rules.py): the end of the lot it
will take, as MSParkingArea::getLastFreePos picks it, not the area's end.

A parking area's roadside lots (`roadsideCapacity`) split its range evenly, lot i ending at
begin + (i + 1) (end - begin) / capacity; its `<space>` lots end at the area's end (with
`--parking.maneuver` where the space projects onto the lane, not modelled: such an area keeps the
area's end). SUMO gives an arriving vehicle the first free lot, or, when the vehicle can
no longer brake before that one (its position plus its brake gap, on the area's edge), the first
free lot beyond; a full area queues it a minGap behind. TraCI reports neither the lots nor which
one a parked vehicle holds: the lots are read from the parking areas of the files SUMO loaded
(sumo/loaded_inputs.py), and
a parked vehicle holds the lot it stands at (TraCI gives its lot's end as its lane position, also
off the road). Before, a commanded vehicle braked for the area's end: at an on-road parking area
(the vehicle stays on its lane) it parked there, up to 40 m beyond plain SUMO's lot (docs/porting.md).
"""

from __future__ import annotations

import math

from sumo_attacks.sumo.loaded_inputs import LoadedInputs
from sumo_attacks.sumo.versions import running_release

POSITION_EPS_M = 0.1  # [m] SUMO's POSITION_EPS
NUMERICAL_EPS_M = 0.001  # [m] SUMO's NUMERICAL_EPS


class ParkingLots:
    """The lots of the loaded parking areas (read once) and SUMO's choice among them."""

    def __init__(self, session, inputs: LoadedInputs | None = None):
        self._session = session
        self._inputs = inputs if inputs is not None else LoadedInputs(session)
        self._areas: dict[str, tuple[int, int, bool]] | None = None  # area id -> (roadside lots, <space> lots, onRoad)
        self._no_passing: dict[tuple[str, str], bool] = {}  # (area id, vClass) -> whether it cannot be passed on its edge
        self._lot_ends: dict[str, list[float] | None] = {}  # area id -> its lots' end positions
        self._ballistic: bool | None = None
        self._decel_mps2: dict[str, float] = {}  # vehicle id -> its decel
        self._must_advance: bool | None = None  # whether this SUMO fills an area nobody can pass from its end

    @property
    def _api(self):
        return self._session._api

    def _read_areas(self) -> dict[str, tuple[int, int, bool]]:
        if self._areas is not None:
            return self._areas
        areas: dict[str, tuple[int, int, bool]] = {}
        try:
            # with manoeuvres, a <space> lot ends where the space projects onto the lane: not modelled
            maneuver = str(self._api.simulation.getOption("parking.maneuver")).lower() in ("true", "1")
            areas = {ident: tuple(area) for ident, area in self._inputs.parking_areas().items()
                     if not (maneuver and area.spaces)}
        except Exception:  # noqa: BLE001 - an older SUMO without getOption: the area's end, as before
            areas = {}
        self._areas = areas
        return areas

    def lot_ends(self, area: str) -> list[float] | None:
        """The end positions of the area's lots in SUMO's order; None when its lots are not known."""
        if area in self._lot_ends:
            return self._lot_ends[area]
        known = self._read_areas().get(area)
        ends = None
        if known is not None and known[0] + known[1] > 0:
            pa = self._api.parkingarea
            lane = pa.getLaneID(area)
            begin_m, end_m = pa.getStartPos(area), pa.getEndPos(area)
            roadside, spaces, _ = known
            ends = []
            if roadside > 0:
                # SUMO sizes the lots along the lane's geometry (interpolateLanePosToGeometryPos)
                shape = self._api.lane.getShape(lane)
                shape_m = sum(math.dist(a, b) for a, b in zip(shape, shape[1:]))
                length_m = self._api.lane.getLength(lane)
                lot_m = (end_m - begin_m) / roadside * (shape_m / length_m if length_m > 0 else 1.0)
                ends = [min(end_m, begin_m + max(POSITION_EPS_M, lot_m * (i + 1))) for i in range(roadside)]
            ends += [end_m] * spaces
        self._lot_ends[area] = ends
        return ends

    def forget(self, vehicle_id: str) -> None:
        self._decel_mps2.pop(vehicle_id, None)

    def _no_passing_area(self, area: str, vehicle_id: str) -> bool:
        """MSParkingArea::mustAdvance: an on-road area whose lane has no neighbour lane the vehicle's
        class may use (so nobody could pass a vehicle parked short of a free lot)."""
        if not self._read_areas().get(area, (0, 0, False))[2] or not self._advances():
            return False
        vclass = self._api.vehicle.getVehicleClass(vehicle_id)
        key = (area, vclass)
        got = self._no_passing.get(key)
        if got is None:
            lanes = self._api.lane
            lane = self._api.parkingarea.getLaneID(area)
            edge, _, index = lane.rpartition("_")
            count = self._api.edge.getLaneNumber(edge)
            got = True
            for other in (int(index) - 1, int(index) + 1):
                if 0 <= other < count:
                    allowed = lanes.getAllowed(f"{edge}_{other}")
                    got = got and bool(allowed) and vclass not in allowed
            self._no_passing[key] = got
        return got

    def _advances(self) -> bool:
        """SUMO 1.28 fills an on-road area nobody can pass from its downstream end (mustAdvance); 1.26 gives
        such an area's vehicles its first free lot as any other's (measured: a one-lane area of 3 lots,
        plain SUMO parked its first three cars at 160, 160, 160 m on 1.28 and 120, 120, 120 m on 1.26)."""
        if self._must_advance is None:
            version = self._session.version_or_blank
            release = running_release(version)  # one that cannot be read is taken for the newest
            self._must_advance = release == (0, 0, 0) or release >= (1, 28, 0)
        return self._must_advance

    def brake_gap_m(self, vehicle_id: str, speed_mps: float, dt_s: float) -> float:
        """MSVehicle::getBrakeGap: MSCFModel::brakeGap at the vehicle's decel, without headway (Euler, or ballistic)."""
        decel = self._decel_mps2.get(vehicle_id)
        if decel is None:
            decel = self._decel_mps2[vehicle_id] = self._api.vehicle.getDecel(vehicle_id)
        if self._ballistic is None:
            self._ballistic = str(self._api.simulation.getOption("step-method.ballistic")).lower() in ("true", "1")
        if decel <= 0:
            return math.inf
        if self._ballistic:
            return speed_mps * speed_mps / (2 * decel)
        reduction = decel * dt_s
        steps = int(speed_mps / reduction)
        return dt_s * (steps * speed_mps - reduction * steps * (steps + 1) / 2)

    def stop_pos_m(self, vehicle_id: str, area: str, end_m: float, brake_pos_m: float) -> float | None:
        """Where SUMO will stop the vehicle in the area (MSParkingArea::getLastFreePos with the
        vehicle's brake position; `end_m`: the area's end); None when its lots are not known."""
        ends = self.lot_ends(area)
        if not ends:
            return None
        v = self._api.vehicle
        free = list(range(len(ends)))
        held: dict[int, str] = {}
        for other in self._api.parkingarea.getVehicleIDs(area):
            if other == vehicle_id or not free:
                continue
            at_m = v.getLanePosition(other)
            lot = min(free, key=lambda i: abs(ends[i] - at_m))
            free.remove(lot)
            held[lot] = other
        last_free_m = self._api.parkingarea.getStartPos(area)
        for i, lot_end_m in enumerate(ends):
            if i not in held:
                last_free_m = lot_end_m
                break
            last_free_m = min(last_free_m, lot_end_m - v.getLength(held[i]) - NUMERICAL_EPS_M)
        if not free:  # full: wait a minGap behind
            return last_free_m - self._session._static(vehicle_id)[0] - POSITION_EPS_M
        if self._no_passing_area(area, vehicle_id):  # on-road, nobody can pass: filled from the downstream end
            return ends[free[-1]]
        min_pos_m = min(end_m, brake_pos_m)
        if last_free_m >= min_pos_m:
            return last_free_m
        for i in free:
            if ends[i] >= min_pos_m:
                return ends[i]
        return brake_pos_m
