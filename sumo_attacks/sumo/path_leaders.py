"""The leader a vehicle follows on its own way through a junction (part of the one door to SUMO,
sumo/session.py's `perceive`).

TraCI's `getLeader` also answers with a *junction foe*: a vehicle inside the junction ahead on an
internal lane the vehicle's own way does not take (one crossing its path, or merging into its
next lane). SUMO's own car-following does not follow such a vehicle: it drives up to the point
where the two paths cross, and on when the foe will have passed it (MSVehicle::adaptToJunctionLeader,
applied in its safe speed). Its follow speed for the foe (`getFollowSpeed`) is therefore often far
lower than what SUMO drives: measured in plain SUMO on 4x4 grids (2 lanes, left turns), SUMO drove
faster than getFollowSpeed for such a leader in 353 of 4,907 vehicle-steps at all-way stops, 28 of
2,920 at priority junctions and 29 of 3,120 at traffic lights, and never faster for a leader on
the vehicle's own lanes. A taken-over vehicle fed the foe as its leader braked for it, up to its
emergency deceleration where SUMO's did not brake at all (`truth --command-truth` on the all-way
stop grid: 5 emergency brakings, plain SUMO none).

So the leader chain an attack corrupts is the one on the vehicle's own way: when SUMO's leader is
a junction foe, the nearest vehicle ahead on the lanes the vehicle will drive (its lane, the
junction lanes of its route's next links, the lanes after them) within the look-ahead takes its place, and
the foe is left to SUMO: the vehicle runs with safe speed on in that step (`junction_foe`, read by
sumo/own_model.py's junction rules), so it yields to the foe as SUMO's own vehicle does.
"""

from __future__ import annotations

import math

WAY_JUNCTIONS = 3  # how many junctions ahead the way is followed

class PathLeaders:
    """The on-path leader questions of one session (composition: the session owns one)."""

    def __init__(self, session):
        self._session = session
        self._lane_links: dict[str, tuple] = {}  # lane id -> its links (only their lanes are read: static)
        self._step = None  # the time of the foes below
        self._foes: set[str] = set()  # vehicles whose SUMO leader was a junction foe in this step

    def junction_foe(self, vehicle_id: str) -> bool:
        """Whether SUMO's leader of this vehicle was a junction foe in this step (left to SUMO's safe speed)."""
        return vehicle_id in self._foes and self._step == self._session.time_s

    def on_path(self, vehicle_id: str, lane: str | None, found: tuple, leader_lane: str | None,
                lookahead_m: float) -> tuple:
        """SUMO's (leader id, gap less minGap) for this vehicle, or, when that leader is a junction foe
        (on an internal lane its own way does not take), the nearest vehicle on its way (("", -1.0) when
        none is within the look-ahead). `lane`, `leader_lane`: their lanes, when known (else asked)."""
        if leader_lane is None:
            leader_lane = self._session._api.vehicle.getLaneID(found[0])
        if not leader_lane.startswith(":"):
            return found
        if lane is None:
            lane = self._session._api.vehicle.getLaneID(vehicle_id)
        if leader_lane == lane:
            return found
        if (any(link[4] == leader_lane for link in self._links(lane))
                and self._session._api.vehicle.getLanePosition(found[0]) < self._session._static(found[0])[1]):
            return found  # it entered the junction from this lane and its back is still on it: SUMO's own model follows it
        way = self._way(vehicle_id, lane)
        if leader_lane in way:
            return found
        now = self._session.time_s
        if self._step != now:
            self._step, self._foes = now, set()
        self._foes.add(vehicle_id)
        return self._nearest_on(vehicle_id, lane, way, lookahead_m)

    def _way(self, vehicle_id: str, lane: str) -> list[str]:
        """The lanes after the vehicle's current one that it will drive, in order: the rest of the junction
        it is in, then, junction by junction along its route (up to WAY_JUNCTIONS), the junction lanes of
        its lane's link to the next edge and the lane it leads to. Read from the lanes' links, not
        getNextLinks: that evaluates whether each link is open, which draws from the vehicles' random
        streams when a vType sets jmIgnoreFoeProb (measured: it changed plain SUMO's trajectories)."""
        v = self._session._api.vehicle
        route, k = v.getRoute(vehicle_id), v.getRouteIndex(vehicle_id)
        way, here = [], lane
        if here.startswith(":"):
            k += 1  # an internal lane lies between route[k] and route[k + 1]
            while here.startswith(":"):
                here = self._session.own_model.lane_after(here)
                if not here:
                    return way
                way.append(here)
        for k in range(k + 1, min(len(route), k + 1 + WAY_JUNCTIONS)):
            link = next((x for x in self._links(here) if x[0].rpartition("_")[0] == route[k]), None)
            if link is None:  # its lane does not lead on (a lane change first): the way ends here
                break
            internal = link[4]
            while internal and internal.startswith(":"):
                way.append(internal)
                internal = self._session.own_model.lane_after(internal)
            way.append(link[0])
            here = link[0]
        return way

    def _links(self, lane: str) -> tuple:
        got = self._lane_links.get(lane)
        if got is None:
            got = self._lane_links[lane] = tuple(self._session._api.lane.getLinks(lane))
        return got

    def _nearest_on(self, vehicle_id: str, lane: str, way: list[str], lookahead_m: float) -> tuple:
        """(id, bumper-to-bumper gap less the vehicle's minGap) of the nearest vehicle on `way` (none on
        its own lane ahead, or SUMO would have named that one), or ("", -1.0)."""
        v = self._session._api.vehicle
        seen = self._session.own_model.lane_length(lane) - v.getLanePosition(vehicle_id)
        min_gap = self._session._static(vehicle_id)[0]
        for here in way:
            if seen - min_gap > lookahead_m:
                break
            best, best_gap = "", math.inf
            for other in self._session._api.lane.getLastStepVehicleIDs(here):
                if other == vehicle_id:
                    continue
                gap = seen + v.getLanePosition(other) - self._session._static(other)[1]
                if gap < best_gap:
                    best, best_gap = other, gap
            if best and best_gap - min_gap <= lookahead_m:
                return best, best_gap - min_gap
            seen += self._session.own_model.lane_length(here)
        return "", -1.0
