"""SUMO's rule for a taken-over vehicle's next stop (part of the junction rules of sumo/own_model.py):
brake for a <stop>, a bus stop, a charging station or a parking area as MSVehicle::planMoveInternal
plans it, queue behind the vehicles already at a stopping place, and drive a waypoint's range at its
speed (docs/porting.md has what was measured behind each)."""

from __future__ import annotations

from typing import Callable

from sumo_attacks.core.approach import free_speed_mps

STOP_END_EPS_M = 0.001  # [m] SUMO's NUMERICAL_EPS, added to a stop's end position (MSVehicle::planMoveInternal)
STOPPED = 1  # bit 0 of getStopState: the vehicle is at its stop
BUS_STOP, CHARGING_STATION = 8, 32  # stopFlags bits of a stop at a bus stop, at a charging station


class StopRules:
    """The next-stop questions of one session's own model (`decel`: vehicle id -> its decel)."""

    def __init__(self, session, decel: Callable[[str], float]):
        self._session = session
        self._decel = decel

    def next_stop_limit(self, vehicle_id: str, speed_mps: float, dt_s: float, lane: str, pos_m: float,
                         beyond_allowed: bool, stops=None) -> float | None:
        """SUMO's braking for the vehicle's next stop (a <stop>, a bus stop, a parking area): the stop
        speed to where it will stop, no harder than the vehicle's comfortable deceleration, as
        MSVehicle::planMoveInternal plans it (docs/porting.md); for a waypoint (a stop passed at a
        speed), `waypoint_limit`. None without a stop ahead, at the stop (SUMO holds the vehicle
        there), and, with `beyond_allowed` (stopping short of the lane end allows the command),
        for a stop beyond the current lane. `stops`: getStops(vehicle_id, 1), when already read."""
        v = self._session._api.vehicle
        if stops is None:
            stops = v.getStops(vehicle_id, 1)
        if not stops:
            return None
        stop = stops[0]
        if stop.speed > 0:
            return self.waypoint_limit(vehicle_id, speed_mps, dt_s, lane, pos_m, stop)
        if v.getStopState(vehicle_id) & STOPPED:
            return None
        stop_edge, _, stop_index = stop.lane.rpartition("_")
        if not lane.startswith(":") and lane.rpartition("_")[0] == stop_edge and stop.endPos + STOP_END_EPS_M >= pos_m:
            # on this edge, SUMO brakes for it whatever lane the vehicle is on
            distance_m = max(0.0, self.stop_end_m(vehicle_id, stop) + STOP_END_EPS_M - pos_m)
        elif beyond_allowed:
            return None
        else:
            distance_m = v.getDrivingDistance(vehicle_id, stop_edge, stop.endPos, int(stop_index))
            if distance_m < 0:  # not on the route ahead (SUMO's invalid distance)
                return None
            distance_m = max(0.0, distance_m + self.stop_end_m(vehicle_id, stop) - stop.endPos + STOP_END_EPS_M)
        return max(v.getStopSpeed(vehicle_id, speed_mps, distance_m), speed_mps - self._decel(vehicle_id) * dt_s, 0.0)

    def waypoint_limit(self, vehicle_id: str, speed_mps: float, dt_s: float, lane: str, pos_m: float, stop) -> float | None:
        """A waypoint: the stop's speed from its startPos to its endPos, and before it SUMO's approach
        speed to that speed at startPos, no harder than decel (MSVehicle::planMoveInternal); None
        beyond endPos or off the route ahead. Not gated by `beyond_allowed`: the approach is a free
        speed, which a stop speed short of the lane end does not bound for every model. A waypoint's
        `until` (SUMO stops there when the vehicle would pass it early) is not modelled."""
        stop_edge, _, stop_index = stop.lane.rpartition("_")
        if not lane.startswith(":") and lane.rpartition("_")[0] == stop_edge and pos_m + STOP_END_EPS_M >= stop.startPos:
            return stop.speed if pos_m <= stop.endPos + STOP_END_EPS_M else None
        if not lane.startswith(":") and lane.rpartition("_")[0] == stop_edge:
            distance_m = stop.startPos - pos_m
        else:
            distance_m = self._session._api.vehicle.getDrivingDistance(vehicle_id, stop_edge, stop.startPos, int(stop_index))
            if distance_m < 0:  # not on the route ahead (SUMO's invalid distance)
                return None
        decel = self._decel(vehicle_id)
        return max(free_speed_mps(speed_mps, decel, distance_m, stop.speed, dt_s), speed_mps - decel * dt_s, 0.0)

    def stop_end_m(self, vehicle_id: str, stop) -> float:
        """Where on its lane the vehicle will stop: the stop's end, or at a bus stop or charging station
        where other vehicles stand, a minGap behind the last of them (SUMO's last free position of the
        stopping place). Elsewhere (a parking area: SUMO picks a free lot) the stop's end."""
        place, flags = stop.stoppingPlaceID, stop.stopFlags
        if not place or not flags & (BUS_STOP | CHARGING_STATION):
            return stop.endPos
        domain = self._session._api.busstop if flags & BUS_STOP else self._session._api.chargingstation
        v = self._session._api.vehicle
        backs = [v.getLanePosition(other) - v.getLength(other) for other in domain.getVehicleIDs(place) if other != vehicle_id]
        if not backs:
            return stop.endPos
        return min(stop.endPos, min(backs) - self._session._static(vehicle_id)[0] - STOP_END_EPS_M)
