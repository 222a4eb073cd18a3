"""How far ahead SUMO's own model looks for leaders (part of sumo/own_model.py's follow speed).

MSVehicle::planMoveInternal adapts the vehicle's speed to its leader on its own lane, then to the
last vehicle on each lane of its way ahead, lane by lane, and stops looking after the link into a
lane once (a link into a normal lane passed) the lanes seen reach beyond
dist = maxV dt + brakeGap(maxV) (maxV: the speed its acceleration reaches in the step; brakeGap at
its decel with its headway tau) and the normal lanes seen after its own are longer than
max(5 x its length, its length + the junction lanes seen) (checkRewindLinkLanes' room). A vehicle
beyond that is not followed at all. TraCI's getLeader names it (within the distance it is asked
for) and getFollowSpeed follows it, which for an IDM car, whose follow speed reacts to a leader
far ahead, is slower than plain SUMO drives: at a roundabout's through lane, a commanded car
accelerated at 1.57 m/s2 where plain SUMO's, with the same leader 48 m ahead beyond its look-ahead,
drove its free speed (1.64), and the differences grew in the entry queues
(tests/test_look_ahead_sumo.py). A Krauss car's follow speed for a leader that far is no lower
than its free speed: the rule changes nothing there.
"""

from __future__ import annotations

import math

CRLL_LOOK_AHEAD = 5  # SUMO's MSVehicle.cpp: the normal lanes seen must be longer than this many vehicle lengths


class LookAhead:
    """The look-ahead questions of one session's OwnModel (composition: it owns one)."""

    def __init__(self, session, lane_length, ballistic):
        self._session = session
        self._lane_length = lane_length  # lane id -> its length (OwnModel's, static)
        self._ballistic = ballistic  # () -> whether SUMO's ballistic update is on (OwnModel's update method)
        self._tau_s: dict[str, float] = {}  # vehicle id -> its vType's headway tau (read once)
        self._max_speed: dict[str, float] = {}  # vehicle id -> its maxSpeed (read once)
        # vehicle id -> (its lane, its route id, the lanes of its way after it as (id, is internal, length)): read once
        # per lane and route (a new route, set by a rerouter or TraCI, has a new id)
        self._ways: dict[str, tuple[str, str, tuple[tuple[str, bool, float], ...]]] = {}

    def forget(self, vehicle_id: str) -> None:
        self._tau_s.pop(vehicle_id, None)
        self._max_speed.pop(vehicle_id, None)
        self._ways.pop(vehicle_id, None)

    def beyond(self, vehicle_id: str, gap_m: float, speed_mps: float, accel_mps2: float, decel_mps2: float,
               dt_s: float) -> bool:
        """Whether a leader whose back is gap_m ahead lies beyond the lanes SUMO's own model of the
        vehicle looks at in this step (it is then not followed: the free road)."""
        session = self._session
        lane, pos_m = session.lane_and_position(vehicle_id)
        if not lane:
            return False
        seen = self._lane_length(lane) - pos_m
        if gap_m <= seen:
            return False  # on its own lane: always followed
        dist = self.distance_m(vehicle_id, speed_mps, accel_mps2, decel_mps2, dt_s)
        if gap_m <= dist:
            return False  # the look-ahead reaches at least this far
        lanes, stopped_at_m = self._looked_at(vehicle_id, lane, seen, dist)
        if any(gap_m <= start_m for _, start_m in lanes):
            return False  # on a lane before one that SUMO looked at
        return stopped_at_m is not None and gap_m > stopped_at_m  # beyond the way read: followed as before

    def lanes_looked_at(self, vehicle_id: str, speed_mps: float, accel_mps2: float, decel_mps2: float,
                        dt_s: float) -> list[tuple[str, float]]:
        """(lane id, how far ahead it begins) of each lane after the vehicle's own that SUMO's own model
        looks at in this step (its leaders followed, its limit planned for), in order."""
        lane, pos_m = self._session.lane_and_position(vehicle_id)
        if not lane:
            return []
        dist = self.distance_m(vehicle_id, speed_mps, accel_mps2, decel_mps2, dt_s)
        return self._looked_at(vehicle_id, lane, self._lane_length(lane) - pos_m, dist)[0]

    def _looked_at(self, vehicle_id: str, lane: str, seen: float, dist: float) -> tuple[list[tuple[str, float]], float | None]:
        """(the lanes of the way SUMO looks at, as (lane id, where it begins); where SUMO stopped looking, the
        beginning of the first lane it did not look at, or None when the way ran out first)."""
        length = self._session._static(vehicle_id)[1]
        seen_internal = seen if lane.startswith(":") else 0.0
        seen_normal = 0.0
        had_normal = False
        lanes = []
        for ahead, internal, ahead_m in self._way(vehicle_id, lane):
            had_normal = had_normal or not internal  # a link into a normal lane
            if had_normal and seen > dist and seen_normal > max(length * CRLL_LOOK_AHEAD, length + seen_internal):
                return lanes, seen  # SUMO stopped looking at the link into this lane
            lanes.append((ahead, seen))
            if internal:
                seen_internal += ahead_m
            else:
                seen_normal += ahead_m
            seen += ahead_m
        return lanes, None

    def distance_m(self, vehicle_id: str, speed_mps: float, accel_mps2: float, decel_mps2: float, dt_s: float) -> float:
        """maxV dt + brakeGap(maxV): the distance ahead SUMO's own model always looks in this step."""
        max_v = min(speed_mps + accel_mps2 * dt_s, self.max_speed_mps(vehicle_id))
        return max_v * dt_s + _brake_gap_m(max_v, decel_mps2, self.tau_s(vehicle_id), dt_s, self._ballistic())

    def max_speed_mps(self, vehicle_id: str) -> float:
        """The vehicle's vType maxSpeed (read once)."""
        if (top := self._max_speed.get(vehicle_id)) is None:
            top = self._max_speed[vehicle_id] = self._session._api.vehicle.getMaxSpeed(vehicle_id)
        return top

    def tau_s(self, vehicle_id: str) -> float:
        """The vehicle's vType headway tau (read once)."""
        if (tau := self._tau_s.get(vehicle_id)) is None:
            tau = self._tau_s[vehicle_id] = self._session._api.vehicle.getTau(vehicle_id)
        return tau

    def _way(self, vehicle_id: str, lane: str) -> tuple[tuple[str, bool, float], ...]:
        route_id = self._session._api.vehicle.getRouteID(vehicle_id)
        got = self._ways.get(vehicle_id)
        if got is None or got[0] != lane or got[1] != route_id:
            lanes = self._session.path_leaders.way(vehicle_id, lane)
            got = self._ways[vehicle_id] = (lane, route_id, tuple((a, a.startswith(":"), self._lane_length(a)) for a in lanes))
        return got[2]


def _brake_gap_m(speed_mps: float, decel_mps2: float, tau_s: float, dt_s: float, ballistic: bool) -> float:
    """MSCFModel::brakeGap(speed, decel, headway): Euler's step-wise sum, or the ballistic formula."""
    if decel_mps2 <= 0.0:
        return math.inf
    if ballistic:
        return speed_mps * (tau_s + 0.5 * speed_mps / decel_mps2)
    reduction = decel_mps2 * dt_s
    steps = int(speed_mps / reduction)
    return dt_s * (steps * speed_mps - reduction * steps * (steps + 1) / 2) + speed_mps * tau_s
