"""SUMO's rule for a taken-over vehicle's next stop (part of the junction rules of sumo/own_model.py):
brake for a <stop>, a bus stop, a charging station or a parking area as MSVehicle::planMoveInternal
plans it, queue behind the vehicles already at a stopping place, and drive a waypoint's range at its
speed (docs/porting.md has what was measured behind each)."""

from __future__ import annotations

from typing import Callable

from sumo_attacks.core.approach import free_speed_mps
from sumo_attacks.sumo.parking_lots import ParkingLots

STOP_END_EPS_M = 0.001  # [m] SUMO's NUMERICAL_EPS, added to a stop's end position (MSVehicle::planMoveInternal)
POSITION_EPS_M = 0.1  # [m] SUMO's POSITION_EPS
STOPPED = 1  # bit 0 of getStopState: the vehicle is at its stop
BUS_STOP, CHARGING_STATION, PARKING_AREA = 8, 32, 64  # stopFlags bits of a stop at a bus stop, a charging station, a parking area


class StopRules:
    """The next-stop questions of one session's own model (`decel`: vehicle id -> its decel;
    `lane_length`: lane id -> its length)."""

    def __init__(self, session, decel: Callable[[str], float], lane_length: Callable[[str], float], inputs=None,
                 free_speed: Callable[..., float] | None = None):
        self._session = session
        # (vid, v, decel, dist, target, dt) -> SUMO's approach speed (sumo/update_method.py; default: the Euler update's)
        self._free_speed = free_speed or (lambda vid, *args: free_speed_mps(*args))
        self._decel = decel
        self._lane_length = lane_length
        self.lots = ParkingLots(session, inputs)  # where in a parking area SUMO stops a vehicle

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
        on_stop_edge = not lane.startswith(":") and lane.rpartition("_")[0] == stop_edge
        if on_stop_edge and stop.endPos + STOP_END_EPS_M >= pos_m:
            # on this edge, SUMO brakes for it whatever lane the vehicle is on
            at = (pos_m, speed_mps, dt_s)  # where on the stop's lane the vehicle is, for SUMO's brake position
            distance_m = max(0.0, self.stop_end_m(vehicle_id, stop, at) + STOP_END_EPS_M - pos_m)
        elif beyond_allowed:
            return None
        else:
            distance_m = v.getDrivingDistance(vehicle_id, stop_edge, stop.endPos, int(stop_index))
            if distance_m < 0:  # not on the route ahead (SUMO's invalid distance)
                return None
            at = (stop.endPos - distance_m, speed_mps, dt_s)  # short of the stop's lane: a negative position on it
            distance_m = max(0.0, distance_m + self.stop_end_m(vehicle_id, stop, at) - stop.endPos + STOP_END_EPS_M)
        return max(v.getStopSpeed(vehicle_id, speed_mps, distance_m), speed_mps - self._decel(vehicle_id) * dt_s, 0.0)

    def waypoint_limit(self, vehicle_id: str, speed_mps: float, dt_s: float, lane: str, pos_m: float, stop) -> float | None:
        """A waypoint: the stop's speed from its startPos to its endPos, and before it SUMO's approach
        speed to that speed at startPos, no harder than decel (MSVehicle::planMoveInternal); None
        from endPos on (or POSITION_EPS short of the lane's end) and off the route ahead. Not gated by `beyond_allowed`: the approach is a free
        speed, which a stop speed short of the lane end does not bound for every model. With an
        `until` the vehicle would reach before passing the range at its speed, SUMO's stop speed to
        the range's end (it waits there until then: `_early_waypoint_limit`)."""
        stop_edge, _, stop_index = stop.lane.rpartition("_")
        decel = self._decel(vehicle_id)
        if not lane.startswith(":") and lane.rpartition("_")[0] == stop_edge and pos_m + STOP_END_EPS_M >= stop.startPos:
            early = self._early_waypoint_limit(vehicle_id, speed_mps, dt_s, decel, stop,
                                               max(0.0, stop.endPos - pos_m) / stop.speed, stop.endPos + STOP_END_EPS_M - pos_m)
            if pos_m >= min(stop.endPos, self._lane_length(lane) - POSITION_EPS_M):
                return early  # passed (MSVehicle::keepStopping), or held at its end until `until`
            return stop.speed if early is None else min(stop.speed, early)
        if not lane.startswith(":") and lane.rpartition("_")[0] == stop_edge:
            distance_m = stop.startPos - pos_m
        else:
            distance_m = self._session._api.vehicle.getDrivingDistance(vehicle_id, stop_edge, stop.startPos, int(stop_index))
            if distance_m < 0:  # not on the route ahead (SUMO's invalid distance)
                return None
        approach = self._free_speed(vehicle_id, speed_mps, decel, distance_m, stop.speed, dt_s)
        limit = max(approach, speed_mps - decel * dt_s, 0.0)
        range_m = stop.endPos - stop.startPos
        early = self._early_waypoint_limit(vehicle_id, speed_mps, dt_s, decel, stop,
                                           distance_m / ((speed_mps + stop.speed) / 2) + range_m / stop.speed,
                                           distance_m + range_m)
        return limit if early is None else min(limit, early)

    def _early_waypoint_limit(self, vehicle_id: str, speed_mps: float, dt_s: float, decel: float, stop,
                              time_to_end_s: float, to_end_m: float) -> float | None:
        """SUMO's waypoint with `until` (MSVehicle::planMoveInternal): when the vehicle would pass the
        range's end before `until` (in `time_to_end_s`, whole milliseconds as SUMO rounds it), the
        stop speed to that end (`to_end_m` ahead), no harder than decel; else None."""
        if stop.until < 0:
            return None
        now_ms = round(self._session._api.simulation.getTime() * 1000)
        until_ms = round(stop.until * 1000)
        if until_ms <= now_ms or until_ms <= now_ms + int(time_to_end_s * 1000 + 0.5):
            return None
        return max(self._session._api.vehicle.getStopSpeed(vehicle_id, speed_mps, max(0.0, to_end_m)), speed_mps - decel * dt_s, 0.0)

    def stop_end_m(self, vehicle_id: str, stop, at: tuple[float, float, float] | None = None) -> float:
        """Where on its lane the vehicle will stop: the stop's end, or at a bus stop or charging station
        where other vehicles stand, a minGap behind the last of them (SUMO's last free position of the
        stopping place); at a parking area, the end of the lot SUMO gives it (sumo/parking_lots.py; `at`:
        the vehicle's position on the stop's lane, negative short of it, its speed and the step, for
        SUMO's brake position)."""
        place, flags = stop.stoppingPlaceID, stop.stopFlags
        if place and flags & PARKING_AREA:
            # SUMO's brake position there (MSVehicle::planMoveInternal), and its stop at the lot's end
            # itself, without the NUMERICAL_EPS other stops get (taken off again here)
            brake_pos_m = at[0] + self.lots.brake_gap_m(vehicle_id, at[1], at[2]) if at is not None else 0.0
            lot_end_m = self.lots.stop_pos_m(vehicle_id, place, stop.endPos, brake_pos_m)
            return stop.endPos if lot_end_m is None else lot_end_m - STOP_END_EPS_M
        if not place or not flags & (BUS_STOP | CHARGING_STATION):
            return stop.endPos
        domain = self._session._api.busstop if flags & BUS_STOP else self._session._api.chargingstation
        v = self._session._api.vehicle
        backs = [v.getLanePosition(other) - v.getLength(other) for other in domain.getVehicleIDs(place) if other != vehicle_id]
        if not backs:
            return stop.endPos
        return min(stop.endPos, min(backs) - self._session._static(vehicle_id)[0] - STOP_END_EPS_M)
