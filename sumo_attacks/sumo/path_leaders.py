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

Nor does SUMO's model follow a vehicle beyond a red light it stops at: MSVehicle::planMoveInternal
looks along its lanes and stops looking at the first closed link, so a leader whose back is past the
stop line at the end of the vehicle's lane (one that turned into the same next lane, or that
crossed on the green before) is not followed while the light is red for the vehicle (or yellow,
where it stops). getLeader names it, and its follow speed can be lower than the stop speed: on a 3x3
actuated one-lane grid, a car commanded with the truth braked for a car beyond its red light (a
U-turn through a short junction) at -5.28 m/s2 where plain SUMO braked at its decel, 4.5, for the
stop line. Such a leader is dropped (`_stops_before`); so is one past a yielding link (a minor link,
a permissive green) that is closed and that the vehicle, within the junction foe distance, can
still stop at (a car about to make a U-turn at a priority junction braked at 5.25 m/s2 for the car
that had made it before; plain SUMO braked at 4.34 for the link). So is one past a yielding link that is
open but that SUMO's model does not request yet: it requests a minor link only once it is within
the link's foe visibility (SUMO's default 4.5 m) or can no longer brake before it at its decel, and
until then drives to stop at the link (MSVehicle::planMoveInternal, `slowedDownForMinor`). A car
about to make a U-turn on a 3x3 priority grid braked at 5.08 m/s2 for a car put back onto the lane
after the turn (a teleport) where plain SUMO braked at 4.5 for the link; a car 23 m before a left
turn braked for the car past the turn's internal junction (tests/test_halted_commands_sumo.py).
There the vehicle runs with safe speed on (the yielding-link rule of sumo/own_model.py), so SUMO's
own safe speed still holds any leader it does follow.
"""

from __future__ import annotations

import math

from sumo_attacks.sumo.crossing_foes import POSITION_EPS_M, CrossingFoes
from sumo_attacks.sumo.own_model import JUNCTION_FOE_DISTANCE_M, TLS_STOP_MARGIN_M
from sumo_attacks.sumo.versions import running_release

WAY_JUNCTIONS = 3  # how many junctions ahead the way is followed
LIGHT_AT_END_M = 0.1  # [m] a light whose stop line is this close to the lane's end is the one at its end
FOE_VISIBILITY_M = 4.5  # [m] SUMO's default foe visibility of a minor link (a connection's `visibility`)

class PathLeaders:
    """The on-path leader questions of one session (composition: the session owns one)."""

    def __init__(self, session):
        self._session = session
        self._lane_links: dict[str, tuple] = {}  # lane id -> its links (only their lanes are read: static)
        self._vias: dict[tuple[str, str], frozenset] = {}  # (edge, lane) -> the junction lanes between them (static)
        self._step = None  # the time of the foes below
        self._foes: set[str] = set()  # vehicles whose SUMO leader was a junction foe in this step
        self._tls_lanes: frozenset | None = None  # the lanes that end at a traffic light (static)
        self._crossing = CrossingFoes(session)
        self._crossing_on: bool | None = None  # the crossing-foe rule holds on this SUMO release (read once)

    @property
    def _api(self):
        return self._session._api

    def junction_foe(self, vehicle_id: str) -> bool:
        """Whether SUMO's leader of this vehicle was a junction foe in this step (left to SUMO's safe speed)."""
        return vehicle_id in self._foes and self._step == self._session.time_s

    def on_path(self, vehicle_id: str, lane: str | None, found: tuple, leader_lane: str | None,
                lookahead_m: float) -> tuple:
        """SUMO's (leader id, gap less minGap) for this vehicle, or, when that leader is a junction foe
        (on an internal lane its own way does not take), the nearest vehicle on its way (("", -1.0) when
        none is within the look-ahead). `lane`, `leader_lane`: their lanes, when known (else asked)."""
        if leader_lane is None:
            leader_lane = self._api.vehicle.getLaneID(found[0])
        if (lane is not None and leader_lane != lane and not lane.startswith(":")
                and self._stops_before(vehicle_id, lane, found[0], leader_lane)):
            return "", -1.0
        if lane is None:
            lane = self._api.vehicle.getLaneID(vehicle_id)
        if not leader_lane.startswith(":"):
            if leader_lane == lane:
                return found
            if not self._merged_from_foe_lane(vehicle_id, lane, found[0], leader_lane):
                return self._unless_waiting_inside(vehicle_id, lane, found, leader_lane)
            self._mark_foe(vehicle_id)
            return self._nearest_on(vehicle_id, lane, self.way(vehicle_id, lane), lookahead_m, skip=found[0])
        if leader_lane == lane:
            return found
        if (any(link[4] == leader_lane for link in self._links(lane))
                and self._session._api.vehicle.getLanePosition(found[0]) < self._session._static(found[0])[1]):
            return found  # it entered the junction from this lane and its back is still on it: SUMO's own model follows it
        way = self.way(vehicle_id, lane)
        if leader_lane in way:
            return self._unless_waiting_inside(vehicle_id, lane, found, leader_lane, way)
        self._mark_foe(vehicle_id)
        return self._nearest_on(vehicle_id, lane, way, lookahead_m)

    def emergency_speed(self, vehicle_id: str, speed_mps: float, dt_s: float) -> float | None:
        """Plain SUMO's speed in this step when a vehicle on a junction lane crossing the vehicle's way
        into the junction at the end of its lane makes SUMO's safe speed lower than its emergency
        deceleration reaches (sumo/crossing_foes.py: commanded with safe speed off), else None. Only
        on SUMO 1.28 and newer: the rule was measured there; on 1.26 its test case's cars did not match."""
        session = self._session
        if self._crossing_on is None:
            release = running_release(session.version_or_blank)
            self._crossing_on = release == (0, 0, 0) or release >= (1, 28, 0)
        if not self._crossing_on:
            return None
        lane, pos_m = session.lane_and_position(vehicle_id)
        if not lane:
            return None
        if lane.startswith(":"):  # inside the junction: the lane's own foes, ahead of the vehicle's front
            if session.own_model.lane_after(lane).startswith(":"):
                return None  # an internal junction ahead (its link leaders are another rule's)
            return self._crossing.emergency_speed(vehicle_id, -pos_m, lane, speed_mps, dt_s)
        to_end_m = session.own_model.lane_length(lane) - pos_m
        if to_end_m - POSITION_EPS_M > speed_mps * speed_mps / (2.0 * session.own_model.decel(vehicle_id)) + 2.0 * speed_mps * dt_s:
            return None  # it can stop before the junction at its decel (and so at its emergency deceleration)
        v = self._api.vehicle
        route, k = v.getRoute(vehicle_id), v.getRouteIndex(vehicle_id)
        if not 0 <= k < len(route) - 1:
            return None
        link = next((x for x in self._links(lane) if x[0].rpartition("_")[0] == route[k + 1]), None)
        if link is None or not link[4] or session.own_model.lane_after(link[4]).startswith(":"):
            return None  # no junction lane, or one with an internal junction (its link leaders are another rule's)
        return self._crossing.emergency_speed(vehicle_id, to_end_m, link[4], speed_mps, dt_s)

    def _unless_waiting_inside(self, vehicle_id: str, lane: str, found: tuple, leader_lane: str,
                               way: list[str] | None = None) -> tuple:
        """`found`, or ("", -1.0) when the vehicle's way to its leader's lane passes an internal junction
        (of the junction it is in, or of the one at the end of its lane, within the junction foe distance)
        that the vehicle can still stop at. Whether SUMO's model waits there, and so does not follow the
        leader beyond it, is decided by the link's opened() for the vehicle's own arrival time and speed,
        which TraCI does not answer (its links' `isOpen` is asked for the current time: measured, it said
        open where plain SUMO waited). The leader is left to SUMO: the vehicle runs with safe speed on
        (marked as yielding to a junction foe), so SUMO's own safe speed holds it at the internal
        junction or follows the leader, as plain SUMO. Before, on a 3x3 one-lane grid whose lights a WAUT
        had switched off (the U-turn and the opposite left turn then run together), a car commanded with
        the truth braked at 5.2 m/s2 for a car that had just departed beyond the U-turn's internal
        junction, where plain SUMO braked at 4.5 to wait at it; and after the lights were switched back
        on, a car braked harder than plain SUMO's for such a car beyond a permissive green U-turn."""
        own = self._session.own_model
        v = self._api.vehicle
        if lane.startswith(":"):
            if not own.lane_after(lane).startswith(":"):
                return found  # no internal junction left in this junction
            seen = own.lane_length(lane) - v.getLanePosition(vehicle_id)
        else:
            if not any(link[4] and own.lane_after(link[4]).startswith(":") for link in self._links(lane)):
                return found  # no internal junction at the end of its lane (static)
            seen = own.lane_length(lane) - v.getLanePosition(vehicle_id)
            if seen > JUNCTION_FOE_DISTANCE_M:
                return found
        if way is None:
            way = self.way(vehicle_id, lane)
        before = lane
        for here in way:
            if before.startswith(":") and here.startswith(":"):  # the internal junction at the end of `before`
                if self._can_stop(vehicle_id, seen):
                    self._mark_foe(vehicle_id)
                    return "", -1.0
                return found  # it cannot stop there: SUMO drives on through it
            if here == leader_lane or not here.startswith(":"):
                return found  # its leader is before the internal junction, or its way takes none
            seen += own.lane_length(here)
            before = here
        return found

    def _can_stop(self, vehicle_id: str, distance_m: float) -> bool:
        """Whether the vehicle can still stop within this distance (at its emergency deceleration: SUMO
        drives on through a closed link it cannot stop at)."""
        v = self._api.vehicle
        speed = v.getSpeed(vehicle_id)
        return distance_m > speed * speed / (2.0 * v.getEmergencyDecel(vehicle_id))

    def _mark_foe(self, vehicle_id: str) -> None:
        now = self._session.time_s
        if self._step != now:
            self._step, self._foes = now, set()
        self._foes.add(vehicle_id)

    def _merged_from_foe_lane(self, vehicle_id: str, lane: str, leader: str, leader_lane: str) -> bool:
        """Whether a leader on a normal lane of the vehicle's way still has its back in the junction
        before it, on an internal lane the vehicle's own way does not take (it merged into that lane
        from another approach). SUMO's own model does not follow it as a leader on that lane (a lane's
        leader search starts at the lane's begin), only as a junction leader, in its safe speed; its
        follow speed at getLeader's gap was far lower than what SUMO drives (a netgenerate spider with
        turnarounds and rerouting, docs/porting.md)."""
        v = self._api.vehicle
        if v.getLanePosition(leader) >= self._session._static(leader)[1]:
            return False  # wholly on its lane
        route, k = v.getRoute(leader), v.getRouteIndex(leader)
        if k < 1:
            return False  # where it came from is not known (a route replaced at this edge)
        key = (route[k - 1], leader_lane)
        vias = self._vias.get(key)
        if vias is None:  # static: the junction lanes from that edge into the leader's lane
            edge = key[0]
            vias = self._vias[key] = frozenset(link[4] for i in range(self._api.edge.getLaneNumber(edge))
                                               for link in self._links(f"{edge}_{i}") if link[0] == leader_lane and link[4])
        return bool(vias) and lane not in vias and not vias.intersection(self.way(vehicle_id, lane))

    def _light_lanes(self) -> frozenset:
        """The lanes that end at a traffic light (static: read once)."""
        if self._tls_lanes is None:
            tl = self._api.trafficlight
            self._tls_lanes = frozenset(lane for tls in tl.getIDList() for lane in tl.getControlledLanes(tls))
        return self._tls_lanes

    def _stops_before(self, vehicle_id: str, lane: str, leader: str, leader_lane: str) -> bool:
        """Whether the vehicle stops at the end of its (normal) lane before its leader, on another lane:
        the leader's back is past the lane's end, and the link there is closed for the vehicle in the
        step the command is driven in: a red light, a yellow one where it stops (as the red-light rule
        of sumo/own_model.py's junction_limit decides it), or a yielding link, within the junction foe
        distance, that is not open and that it can still stop at (SUMO drives on through a closed
        link it cannot stop at, with its emergency deceleration), or that is open but not requested
        yet (farther than the foe visibility and beyond the vehicle's brake gap at its decel; a leader
        on the link's own junction lane still counts: SUMO's wait speed at the link holds it)."""
        session = self._session
        own = session.own_model
        v = self._api.vehicle
        to_end_m = own.lane_length(lane) - session.position_m(vehicle_id)
        light = lane in self._light_lanes()
        if not light and (to_end_m > JUNCTION_FOE_DISTANCE_M
                          or all(link[1] and link[5] != "g" for link in self._links(lane))):
            return False  # no yielding link at its end (static without a light): asked nothing
        if (any(link[4] == leader_lane for link in self._links(lane))
                and v.getLanePosition(leader) < session._static(leader)[1]):
            return False  # it entered the junction from this lane and its back is still on it: SUMO follows it
        dt_s = session.step_length_s
        if light:
            tls = v.getNextTLS(vehicle_id)
            if tls and tls[0][2] <= to_end_m + LIGHT_AT_END_M:
                tls_id, link, dist_m, state = tls[0]
                state = own._lights.state_next_step(tls_id, link, state, dt_s)
                if state in "rRu":
                    return True
                if state in "yY":
                    speed = v.getSpeed(vehicle_id)
                    stop = v.getStopSpeed(vehicle_id, speed, dist_m - TLS_STOP_MARGIN_M)
                    return stop >= speed - own.decel(vehicle_id) * dt_s
            if to_end_m > JUNCTION_FOE_DISTANCE_M:
                return False
        link = self._link_to_route(vehicle_id, lane)
        if link is None or (link[1] and link[5] != "g"):
            return False  # a link with priority
        speed = v.getSpeed(vehicle_id)
        if link[2]:  # open: not requested yet while the vehicle can brake before it, short of where it sees its foes
            return (leader_lane != link[4] and to_end_m > FOE_VISIBILITY_M
                    and own.stops.lots.brake_gap_m(vehicle_id, speed, dt_s) < to_end_m)
        return to_end_m > speed * speed / (2.0 * v.getEmergencyDecel(vehicle_id))

    def _link_to_route(self, vehicle_id: str, lane: str):
        """The link from a normal lane to the next edge of the vehicle's route, as TraCI's lane links give
        it now (whether it is open included; None when there is none)."""
        v = self._api.vehicle
        route, k = v.getRoute(vehicle_id), v.getRouteIndex(vehicle_id)
        if not 0 <= k < len(route) - 1:
            return None
        return next((x for x in self._api.lane.getLinks(lane) if x[0].rpartition("_")[0] == route[k + 1]), None)

    def way(self, vehicle_id: str, lane: str) -> list[str]:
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

    def _open(self, internal_lane: str, following: str) -> bool:
        """Whether the link from an internal lane to the next lane of the way is open now (TraCI's
        lane links, asked afresh: an internal junction's link opens and closes with its foes)."""
        link = next((x for x in self._api.lane.getLinks(internal_lane) if following in (x[0], x[4])), None)
        return link is None or bool(link[2])

    def _links(self, lane: str) -> tuple:
        got = self._lane_links.get(lane)
        if got is None:
            got = self._lane_links[lane] = tuple(self._session._api.lane.getLinks(lane))
        return got

    def _nearest_on(self, vehicle_id: str, lane: str, way: list[str], lookahead_m: float, skip: str = "") -> tuple:
        """(id, bumper-to-bumper gap less the vehicle's minGap) of the nearest vehicle on `way` other than
        `skip` (none on its own lane ahead, or SUMO would have named that one), or ("", -1.0). The search
        stops at a closed link out of an internal lane (an internal junction the vehicle waits at, for a
        foe that merges or crosses there): SUMO's model stops looking ahead at the first closed link.
        Before, a car commanded with the truth that waited at the internal junction of a U-turn on a
        3x3 delay-based light grid was given the car beyond it (0.87 m inside its minGap) and
        stopped at once (-6.51 m/s2) where plain SUMO braked at 4.5 to the junction's stop point."""
        v = self._api.vehicle
        seen = self._session.own_model.lane_length(lane) - v.getLanePosition(vehicle_id)
        min_gap = self._session._static(vehicle_id)[0]
        before = lane
        for here in way:
            if seen - min_gap > lookahead_m:
                break
            if before.startswith(":") and (not self._open(before, here)
                                           or here.startswith(":") and self._can_stop(vehicle_id, seen)):
                break  # it waits (or may wait) at this internal junction: SUMO's model does not look past it
            before = here
            best, best_gap = "", math.inf
            for other in self._api.lane.getLastStepVehicleIDs(here):
                if other == vehicle_id or other == skip:
                    continue
                gap = seen + v.getLanePosition(other) - self._session._static(other)[1]
                if gap < best_gap:
                    best, best_gap = other, gap
            if best and best_gap - min_gap <= lookahead_m:
                return best, best_gap - min_gap
            seen += self._session.own_model.lane_length(here)
        return "", -1.0
