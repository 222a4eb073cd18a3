"""The leader SUMO's own car-following follows where TraCI's getLeader (VAR_LEADER) does not report it
(part of the one door to SUMO, sumo/session.py).

SUMO's own model of a vehicle follows every vehicle whose back is on its lane ahead of it, also one
whose front is already on a lane beyond (a junction's internal lane, the next edge): a vehicle that
*partially occupies* the lane. It follows it at the true gap, negative ones too (a W99 car creeps into
minGap; SUMO's speed for it is then getFollowSpeed at that negative gap, measured). getLeader differs
in two ways (SUMO 1.28, MSLane::getLeaderOnConsecutive and libsumo's Vehicle::getLeader):

  * a partial occupier of the follower's lane is its leader only while the gap (bumper to bumper
    less the follower's minGap) is above 0; at 0 or below getLeader looks beyond the lane. Where
    the follower's route ends on the lane, or turns onto another link, it reports no leader (or a
    farther one) and the plug-in's model would see a free road;
  * a leader on an internal lane (the follower is not on it, or on another link's) has its gap
    raised to 0: a negative gap to a partial occupier, or to a leader just inside the junction
    while the follower is within minGap of its stop line, reads as 0.

`OverlapLeaders.corrected` puts back what SUMO's own model follows: a vehicle whose back lies on the
follower's lane ahead of it, reached through the links of that lane (the internal lanes of the
junction, then the first lane beyond it), at its true gap, when it is nearer than what getLeader
reported; and the true (negative) gap of a leader on an internal lane whose reported gap is 0.

Such a vehicle does not come from nowhere: the follower approached it while getLeader still reported
it (gap above 0). So only the leader perceived in the step before is checked, when getLeader reports
another (or the same one at a gap of 0); a vehicle read for the first time (or again, after a step it
was not read) is checked against every lane its lane leads to. In every other step nothing more is
asked of SUMO. Not covered: the sublane model's and continuous lane changes' partial occupation of a
neighbour lane (SUMO's own checks differ there), a vehicle beyond the first lane after the junction.
"""

from __future__ import annotations

import math

GAP_EPS_M = 1e-9  # [m] a gap of 0 below which getLeader's 0 is taken for a raised negative gap


class OverlapLeaders:
    """The corrected leader of each vehicle, with one step of memory (composition: the session owns one)."""

    def __init__(self, session):
        self._session = session
        self._ahead: dict[str, tuple] = {}  # lane -> ((lane, its start from this lane's end, internal), ...)
        self._length_m: dict[str, float] = {}
        self._edge: dict[str, str] = {}
        self._now: float | None = None
        self._last: dict[str, str] = {}  # vehicle -> the leader returned in the step before ('' for none)
        self._this: dict[str, str] = {}  # the same, for this step

    def forget(self, vehicle_id: str) -> None:
        self._last.pop(vehicle_id, None)
        self._this.pop(vehicle_id, None)

    def step_memory(self, now: float) -> tuple[dict, dict]:
        """(vehicle -> its leader returned in the step before, the same for this step, `now`): the leaders
        of this step become the step before's at the first question of a new step."""
        if now != self._now:
            self._now, self._last, self._this = now, self._this, {}
        return self._last, self._this

    def corrected(self, vehicle_id: str, found, results: dict):
        """SUMO's (leader id, gap less minGap) of the vehicle as its own model follows it; `found` is
        getLeader's answer (None or ('', -1) for none), `results` the vehicle's subscription results of
        this step (its lane and position are read from them when there)."""
        now = self._session._now_s  # the step's time, set by begin_step (else asked)
        self.step_memory(now if now is not None else self._session.time_s)
        leader, gap = (found[0], found[1]) if found and found[0] else ("", math.inf)
        before = self._last.get(vehicle_id)
        if before is None:
            candidates = None  # read for the first time: every lane ahead is looked at
        else:
            candidates = []
            if before and before != leader:
                candidates.append(before)
            if leader and gap == 0.0:  # perhaps raised to 0 (a leader on an internal lane)
                candidates.append(leader)
        if candidates == [] or gap < 0.0:  # nothing to check; a negative gap is never raised
            self._this[vehicle_id] = leader
            return found
        try:
            better = self._nearer(vehicle_id, leader, gap, candidates, results)
        except self._session._errors:  # a vehicle left within the step
            better = None
        if better is None:
            self._this[vehicle_id] = leader
            return found
        self._this[vehicle_id] = better[0]
        return better

    def _nearer(self, vehicle_id: str, leader: str, gap: float, candidates, results: dict):
        """(id, gap) of a vehicle SUMO's own model follows nearer than getLeader's, or None."""
        session = self._session
        lane, pos = self._lane_position(vehicle_id, results)
        if not lane:
            return None  # parked off the road
        length = self._length(lane)
        min_gap = session.min_gap_m(vehicle_id)
        if leader and gap != 0.0 and pos + min_gap + gap < length:
            return None  # getLeader's leader has its back on this lane: nothing on it comes first
        ahead = self._lanes_ahead(lane)
        if not ahead:
            return None
        starts = {y: (d, internal) for y, d, internal in ahead}
        if candidates is None:  # the rearmost vehicle on every lane ahead
            candidates = [ids[0] for ids in map(session._api.lane.getLastStepVehicleIDs, starts) if ids]
            if leader and gap == 0.0 and leader not in candidates:
                candidates.append(leader)
        best = None  # (id, gap, its front on this lane's axis)
        arrived = session.arrived_ids()
        for other in candidates:
            if other == vehicle_id or other in arrived or session._subs.has_left(other):
                continue  # over traci, asking about a vehicle gone (arrived, removed by the user) makes SUMO print an error
            other_lane, other_pos = session.lane_and_position(other)
            start = starts.get(other_lane)
            if start is None:
                continue  # not on a lane this one leads to
            d, internal = start
            back = length + d + other_pos - session._static(other)[1]  # its back, on this lane's axis
            other_gap = back - pos - min_gap
            if other == leader:  # getLeader's own, at a gap raised to 0 (its back may be off this lane)
                if gap == 0.0 and internal and other_gap < -GAP_EPS_M:
                    return other, other_gap
                continue
            if back >= length or other_gap >= gap:
                continue  # its back is not on this lane, or getLeader's leader is nearer
            if not internal and not self._came_from(other, vehicle_id, lane):
                continue
            front = length + d + other_pos
            if best is None or front < best[2]:  # SUMO's leader on the lane: the next front ahead
                best = (other, other_gap, front)
        return None if best is None else (best[0], best[1])

    def _came_from(self, other: str, vehicle_id: str, lane: str) -> bool:
        """Whether `other`, on a normal lane after this one, came over the edge this vehicle is on (a
        lane beyond a junction is entered from several)."""
        v = self._session._api.vehicle
        route, k = v.getRoute(other), v.getRouteIndex(other)
        if lane.startswith(":"):
            own = v.getRoute(vehicle_id)[v.getRouteIndex(vehicle_id)]  # inside a junction: the edge before it
        else:
            own = self._edge.get(lane)
            if own is None:
                own = self._edge[lane] = self._session._api.lane.getEdgeID(lane)
        return 0 < k < len(route) and route[k - 1] == own

    def _lane_position(self, vehicle_id: str, results: dict) -> tuple[str, float]:
        from sumo_attacks.sumo.subscriptions import variables

        names = variables()
        lane, pos = results.get(names.lane), results.get(names.lane_position)
        if lane is None or pos is None:
            v = self._session._api.vehicle
            return v.getLaneID(vehicle_id), v.getLanePosition(vehicle_id)
        return lane, pos

    def _length(self, lane: str) -> float:
        got = self._length_m.get(lane)
        if got is None:
            got = self._length_m[lane] = self._session._api.lane.getLength(lane)
        return got

    def _lanes_ahead(self, lane: str) -> tuple:
        """The lanes this one leads to, through its links: the internal lanes of the junction ahead and
        the first normal lane after it, each with its start's distance from this lane's end."""
        got = self._ahead.get(lane)
        if got is None:
            found: list = []
            todo = [(lane, 0.0)]
            while todo:
                here, d = todo.pop()
                for link in self._session._api.lane.getLinks(here):
                    nxt = link[4] or link[0]  # the internal lane through the junction, else the next lane
                    if not nxt or nxt == lane:  # a lane looping onto itself: its vehicles are on it, not ahead
                        continue
                    internal = nxt.startswith(":")
                    found.append((nxt, d, internal))
                    if internal:
                        todo.append((nxt, d + self._length(nxt)))
            got = self._ahead[lane] = tuple(found)
        return got
