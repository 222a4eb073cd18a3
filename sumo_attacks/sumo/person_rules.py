"""SUMO's rule for persons on a taken-over vehicle's path (part of the junction rules of
sumo/own_model.py): whether a pedestrian walks on the lanes ahead of the vehicle (a road without a
sidewalk, a shared space) or on a crossing or walking area its way through the junctions ahead
crosses.

SUMO's vehicles brake for both in their safe speed (MSVehicle::planMoveInternal: the persons on
the lanes ahead, and the link leaders of a crossing), and TraCI lists neither as a leader
(`getLeader`) or a junction foe (`getJunctionFoes`, measured). A commanded vehicle under speed mode
24 (safe speed off) drove through them: on a junction with crossings, `truth --command-truth` of
ACC cars hit a pedestrian plain SUMO's cars had braked for; on a road without a sidewalk, ACC cars
that plain SUMO kept at walking speed behind a pedestrian hit 7 (docs/porting.md). While this
rule finds a person, the command runs with safe speed on, as for a junction foe: the vehicle then
brakes for the person as SUMO's own does (and an attack cannot make it faster than SUMO's safe
speed for its true leader in those steps).
"""

from __future__ import annotations

from typing import Callable

from sumo_attacks.sumo.connection import float_or

PERSON_DISTANCE_M = 50.0  # [m] how far ahead persons are looked for (at least; the braking distance when longer)
PEDESTRIAN = "pedestrian"


class PersonRules:
    """The person questions of one session's own model (`lane_length`: lane id -> its length)."""

    def __init__(self, session, lane_length: Callable[[str], float], lane_after: Callable[[str], str]):
        self._session = session
        self._lane_length = lane_length
        self._after = lane_after  # internal lane -> the lane after it (the own model's, static)
        self._walkable: dict[str, bool] = {}  # lane id -> pedestrians may walk on it (static)
        self._edge: dict[str, str] = {}  # lane id -> its edge (static)
        self._foot_foes: dict[str, tuple[str, ...]] = {}  # internal lane -> its pedestrian-only foe edges (static)
        self._step = None  # the time the cache below is of
        self._on_edge: dict[str, tuple[str, ...]] = {}  # edge -> its persons in that step
        self._active: int | None = None  # persons in the simulation (departed less arrived), counted by count_step

    def person_on_path(self, vehicle_id: str, speed_mps: float, decel_mps2: float, dt_s: float, lane: str,
                       pos_m: float, links) -> bool:
        """Whether a person is on the vehicle's lane ahead of it, on a lane of its route within the look-ahead
        (PERSON_DISTANCE_M, or its braking distance when longer), or on a crossing or walking area that one
        of the junction lanes on that way crosses. `links`: the vehicle's next links of this step, when
        already read (None otherwise)."""
        if not self._persons_now():
            return False
        horizon = max(PERSON_DISTANCE_M, speed_mps * speed_mps / (2.0 * decel_mps2) + 2.0 * speed_mps * dt_s)
        if self._walkable_lane(lane) and self._person_ahead_on(lane, pos_m - self._session._static(vehicle_id)[1]):
            return True
        seen = self._lane_length(lane) - pos_m
        here = lane
        while here.startswith(":"):  # inside a junction: the rest of its lanes, to the next normal lane
            if self._crossed_occupied(here):
                return True
            here = self._after(here)
            if not here:
                return False
            if self._walkable_lane(here) and self._persons_on(self._edge_of(here), here):
                return True
            seen += self._lane_length(here)
        if seen > horizon:
            return False
        if links is None:
            links = self._session._api.vehicle.getNextLinks(vehicle_id)
        for link in links:
            if seen > horizon:
                break
            via, next_lane = link[4], link[0]
            while via and via.startswith(":"):  # the lanes through the junction (an internal junction's too)
                if self._crossed_occupied(via) or (self._walkable_lane(via) and self._persons_on(self._edge_of(via), via)):
                    return True
                seen += self._lane_length(via)
                after = self._after(via)
                via = after if after.startswith(":") else ""
            if next_lane and self._walkable_lane(next_lane) and self._persons_on(self._edge_of(next_lane), next_lane):
                return True
            if next_lane:
                seen += self._lane_length(next_lane)
        return False

    def count_step(self) -> None:
        """Count the persons that departed and arrived in the step just made (every step: the session's
        begin_step). SUMO's own counters, not person.getIDCount, which creates SUMO's person control when
        the simulation has none, and that then costs every later step: 3 % of MSNet::simulationStep on
        bench_perf.py's grid without persons (callgrind, 200 s: 3.736 G against 3.628 G)."""
        sim = self._session._api.simulation
        if self._active is None:  # the first step counted: persons already in when attach came in late
            late = self._session.adopted and sim.getTime() > float_or(self._session.option("begin"), 0.0) + sim.getDeltaT()
            self._active = self._session._api.person.getIDCount() if late else 0
            if late:
                return
        self._active += sim.getDepartedPersonNumber() - sim.getArrivedPersonNumber()

    def _persons_now(self) -> bool:
        """Whether any person is in the simulation in this step (its edge cache kept for the step)."""
        now = self._session.time_s
        if self._step != now:
            self._step = now
            self._on_edge = {}
        return bool(self._active)

    def _persons_on(self, edge: str, lane: str | None = None) -> bool:
        """Whether a person is on this edge (on `lane` of it, when given and the edge has other lanes)."""
        ids = self._on_edge.get(edge)
        if ids is None:
            ids = self._on_edge[edge] = tuple(self._session._api.edge.getLastStepPersonIDs(edge))
        if not ids or lane is None:
            return bool(ids)
        person = self._session._api.person
        return any(person.getLaneID(p) == lane for p in ids)

    def _person_ahead_on(self, lane: str, from_m: float) -> bool:
        """Whether a person on `lane` is at or beyond from_m (the vehicle's back)."""
        edge = self._edge_of(lane)
        if not self._persons_on(edge):
            return False
        person = self._session._api.person
        return any(person.getLaneID(p) == lane and person.getLanePosition(p) >= from_m for p in self._on_edge[edge])

    def _crossed_occupied(self, internal_lane: str) -> bool:
        """Whether a person is on one of the crossings or walking areas this junction lane crosses."""
        foes = self._foot_foes.get(internal_lane)
        if foes is None:
            lanes = self._session._api.lane
            foes = self._foot_foes[internal_lane] = tuple(dict.fromkeys(
                self._edge_of(f) for f in lanes.getInternalFoes(internal_lane) if self._pedestrians_only(f)))
        return any(self._persons_on(edge) for edge in foes)

    def _pedestrians_only(self, lane: str) -> bool:
        allowed = self._session._api.lane.getAllowed(lane)
        return tuple(allowed) == (PEDESTRIAN,)

    def _walkable_lane(self, lane: str) -> bool:
        got = self._walkable.get(lane)
        if got is None:
            got = self._walkable[lane] = PEDESTRIAN not in self._session._api.lane.getDisallowed(lane)
        return got

    def _edge_of(self, lane: str) -> str:
        got = self._edge.get(lane)
        if got is None:
            got = self._edge[lane] = self._session._api.lane.getEdgeID(lane)
        return got
