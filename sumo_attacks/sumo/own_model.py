"""SUMO's own model of a simulation's vehicles, asked about any input, corrupted or not.

The controller of a taken-over vehicle asks it for the speed the vehicle's own car-following
model (its vType's: Krauss, IDM, ACC, CACC, ...) would drive next on the input the attack made
it perceive (`follow_speed`), and for the speed SUMO's junction rules allow it (`junction_limit`:
red lights, yielding links, lane ends, slower lanes ahead, its next stop). docs/porting.md has what was
measured behind each rule.
"""

from __future__ import annotations

import math

from sumo_attacks.core.dawdle import DAWDLING_MODELS
from sumo_attacks.sumo.arrival_rule import ArrivalRule
from sumo_attacks.sumo.dawdling import Dawdling
from sumo_attacks.sumo.idm_approach import IdmApproach
from sumo_attacks.sumo.link_planning import planning_speed_mps
from sumo_attacks.sumo.lane_change import LaneChangeRequests
from sumo_attacks.sumo.look_ahead import LookAhead
from sumo_attacks.sumo.loaded_inputs import LoadedInputs
from sumo_attacks.sumo.person_rules import PersonRules
from sumo_attacks.sumo.speed_signs import SpeedSigns
from sumo_attacks.sumo.stop_rules import StopRules
from sumo_attacks.sumo.tls_rules import LightPhases
from sumo_attacks.sumo.update_method import UpdateMethod
from sumo_attacks.sumo.vtype_models import VTypeModels

FREE_ROAD_GAP_M = 1e4  # [m] the gap getFollowSpeed is given for "no leader"
TLS_STOP_MARGIN_M = 1.0  # [m] short of the stop line, where plain SUMO stops (measured: docs/porting.md)
JUNCTION_FOE_DISTANCE_M = 50.0  # [m] how far ahead junction foes are looked for
GENERIC_FREE_ROAD_MODELS = frozenset({"ACC"})
# car-following models whose follow speed keeps no state between calls: SUMO's own safe speed for
# the vehicle is then what getFollowSpeed gives (for ACC and CACC it was not: tests/test_fidelity_sumo.py)
STATELESS_MODELS = frozenset({"Krauss", "KraussOrig1", "KraussPS", "IDM"})
# models whose follow speed brakes toward a lane limit below the speed by itself (the limit is IDM's desired speed)
LIMIT_DESIRED_MODELS = frozenset({"IDM"})
UNREGULATED_MARGIN_M = 0.1  # [m] getJunctionFoes stops this far short of an unregulated junction
GATE_PROBE_MARGIN_M = 0.01  # [m] taken off the gate's probe gap: a shorter gap never allows a higher stop speed


class OwnModel:
    """The vehicle-model questions of one SumoSession (composition: the session owns one)."""

    def __init__(self, session):
        self._session = session
        self._accel_mps2: dict[str, float] = {}
        self._decel_mps2: dict[str, float] = {}
        self._follow_params: dict[str, tuple[float, float, float]] = {}  # vehicle id -> (minGap, accel, decel)
        self._free_road_generic: dict[str, bool] = {}
        self._limit_decel: dict[str, bool] = {}  # vehicle id -> its model brakes for a lower limit at decel (Krauss's)
        self._limit_desired: dict[str, bool] = {}  # vehicle id -> its model's desired speed is the limit (IDM's)
        self._stateless: dict[str, bool] = {}
        types = VTypeModels(session)  # which carFollowModel a vehicle's vType has (sumo/vtype_models.py)
        self._model, self._vtype = types.model, types.vtype
        # its dawdling, which SUMO skips for a commanded vehicle (sumo/dawdling.py)
        self.dawdling = Dawdling(session, self._model, self._vtype, self._accel, self._decel)
        self.dawdle = self.dawdling.dawdle
        self._speed_factor: dict[str, float] = {}  # vehicle id -> its speedFactor
        self._lights = LightPhases(session)  # a light's state in the next step (sumo/tls_rules.py)
        self._yielding: set[str] = set()  # commanded vehicles that approached or are in a junction through a minor link
        self._lane_length_m: dict[str, float] = {}  # lane id -> its length (static)
        self._unregulated: frozenset[str] | None = None  # the network's unregulated junctions (read once)
        self._to_junction: dict[str, str] = {}  # edge id -> the junction it ends at (static)
        self._lane_after: dict[str, str] = {}  # internal lane id -> the lane after it (static)
        self.update = UpdateMethod(session)  # Euler or ballistic, and SUMO's approach speed under it (sumo/update_method.py)
        inputs = LoadedInputs(session)  # arrivals, parking areas, speed signs of the loaded files, read in one pass
        self.signs = SpeedSigns(session, inputs)  # a sign's step, foreseen (sumo/speed_signs.py)
        self.look_ahead = LookAhead(session, self.lane_length, self.update.ballistic)  # how far SUMO's model looks
        self.idm_approach = IdmApproach(session, self._model, self._vtype, self._accel, self._decel, self.speed_factor,
                                        self._allowed_speed, self.look_ahead)
        self.stops = StopRules(session, self._decel, self.lane_length, inputs, self.update.free_speed)  # its next stop's rule
        self.arrival = ArrivalRule(session, self._decel, self.lane_length, inputs, self.update.free_speed)  # arrivalSpeed
        self.persons = PersonRules(session, self.lane_length, self.lane_after)  # persons on the way (sumo/person_rules.py)
        self.lane_change = LaneChangeRequests(session, self._decel, self.dawdle, self._model)  # its speed requests (sumo/lane_change.py)
        self.gate = True  # the far-from-the-lane-end gate of junction_limit (off: every rule is polled every step)

    def forget(self, vehicle_id: str) -> None:
        for kept in (self._accel_mps2, self._decel_mps2, self._follow_params, self._free_road_generic, self._limit_decel,
                     self._limit_desired, self._stateless, self._speed_factor):
            kept.pop(vehicle_id, None)
        self._yielding.discard(vehicle_id)
        self.stops.lots.forget(vehicle_id)
        self.arrival.forget(vehicle_id)
        self.lane_change.forget(vehicle_id)
        self.look_ahead.forget(vehicle_id)
        self.idm_approach.forget(vehicle_id)
        self.dawdling.forget(vehicle_id)
        self.update.forget(vehicle_id)

    def _accel(self, vehicle_id: str) -> float:
        got = self._accel_mps2.get(vehicle_id)
        if got is None:
            got = self._accel_mps2[vehicle_id] = self._session._api.vehicle.getAccel(vehicle_id)
        return got

    def _decel(self, vehicle_id: str) -> float:
        got = self._decel_mps2.get(vehicle_id)
        if got is None:
            got = self._decel_mps2[vehicle_id] = self._session._api.vehicle.getDecel(vehicle_id)
        return got

    decel = _decel  # the vehicle's vType decel (asked once, then cached), for the session's other rules

    def follow_speed(self, vehicle_id: str, speed_mps: float, gap_m: float, leader_speed_mps: float, leader_id: str,
                     dt_s: float) -> float:
        """The speed SUMO's own car-following model of this vehicle (its vType's: Krauss, IDM, ACC, ...)
        would drive next, given this (possibly corrupted) input: min(v + accel dt, its speed cap,
        getFollowSpeed(v, gap - minGap, leader speed)). A gap of math.inf is the free road."""
        session = self._session
        v = session._api.vehicle
        own = self._follow_params.get(vehicle_id)
        if own is None:
            own = self._follow_params[vehicle_id] = (session._static(vehicle_id)[0], self._accel(vehicle_id), self._decel(vehicle_id))
        min_gap, accel, decel = own
        read = session._read_now  # session.speed_cap_mps, without its call when perceive just read the vehicle
        cap = read[3] if read is not None and read[0] == vehicle_id else session.speed_cap_mps(vehicle_id)
        if cap is None:
            cap = v.getAllowedSpeed(vehicle_id)  # already times the speedFactor (session.speed_cap_mps)
        if self.signs.any():
            cap = self.signs.cap(vehicle_id, read, cap)
        cap = self.update.toward_cap(vehicle_id, speed_mps, cap, dt_s)  # spread over its action step (finalizeSpeed)
        bound = cap
        if cap < speed_mps:  # a limit below its speed (a sign, one set by TraCI): docs/porting.md
            if self._model_in(vehicle_id, self._limit_decel, DAWDLING_MODELS):
                cap = bound = max(cap, speed_mps - decel * dt_s)  # Krauss brakes toward it at decel (finalizeSpeed's vMin)
            elif self._model_in(vehicle_id, self._limit_desired, LIMIT_DESIRED_MODELS):
                bound = math.inf  # IDM's desired speed: its own follow speed brakes toward it, not capped there
        if math.isfinite(gap_m) and self.look_ahead.beyond(vehicle_id, gap_m, speed_mps, accel, decel, dt_s):
            gap_m = math.inf  # beyond SUMO's own look-ahead (sumo/look_ahead.py): not followed
        if math.isfinite(gap_m):
            leader_decel = (self._decel_mps2.get(leader_id) or self._decel(leader_id)) if leader_id else decel
            raw = session.raw  # libsumo's own call, without its wrapper (sumo/connection.py raw_libsumo)
            follow = (raw.vehicle_getFollowSpeed if raw is not None else v.getFollowSpeed)(
                vehicle_id, speed_mps, gap_m - min_gap, leader_speed_mps, leader_decel, leader_id)
        elif self._model_in(vehicle_id, self._free_road_generic, GENERIC_FREE_ROAD_MODELS):
            follow = cap
        else:  # no leader within the look-ahead: a far leader at the speed cap is SUMO's free road
            follow = v.getFollowSpeed(vehicle_id, speed_mps, FREE_ROAD_GAP_M, cap, decel, "")
        return min(speed_mps + accel * dt_s, bound, follow)

    def planning_speed(self, vehicle_id: str, speed_mps: float, chain, dt_s: float) -> float:
        """The speed SUMO plans the vehicle's approach to its next link from (sumo/link_planning.py)."""
        return planning_speed_mps(self._session, vehicle_id, speed_mps, chain, dt_s, self._accel(vehicle_id),
                                  self._allowed_speed(vehicle_id))

    def _allowed_speed(self, vehicle_id: str) -> float:
        """The vehicle's allowed speed on its lane (its subscription's in this step, else asked)."""
        got = self._session.speed_cap_mps(vehicle_id)
        return got if got is not None else self._session._api.vehicle.getAllowedSpeed(vehicle_id)

    def _model_in(self, vehicle_id: str, known: dict[str, bool], models: frozenset) -> bool:
        """Whether the vehicle's vType's model is one of `models` (asked once per vehicle, kept in `known`)."""
        if (got := known.get(vehicle_id)) is None:
            got = known[vehicle_id] = self._model(vehicle_id) in models
        return got

    def safe_speed_matches(self, vehicle_id: str) -> bool:
        """Whether SUMO's own safe speed for this vehicle's leader is what follow_speed gives: its
        vType's model is known (from the input files) and keeps no state (STATELESS_MODELS)."""
        return self._model_in(vehicle_id, self._stateless, STATELESS_MODELS)

    def held_speed(self, vehicle_id: str, time_s: float, speed_mps: float, dt_s: float) -> float | None:
        """None when the step from time_s is one of the vehicle's action points (every step, unless its
        vType's actionStepLength is longer than the step); between them, the speed it drives keeping its
        acceleration, as SUMO plans anew only every actionStepLength (from getLastActionTime, in ms), with
        the lane changer's request of the last action point (sumo/lane_change.py held_cap)."""
        action_s = self.update.action_step_s(vehicle_id)
        if action_s <= dt_s + 1e-9:
            return None
        v = self._session._api.vehicle
        if round((time_s - v.getLastActionTime(vehicle_id)) * 1000.0) % round(action_s * 1000.0) == 0:
            return None
        held = max(0.0, speed_mps + v.getAcceleration(vehicle_id) * dt_s)
        request = self.lane_change.held_cap(vehicle_id, speed_mps, dt_s)
        return held if request is None else min(held, request)

    def speed_factor(self, vehicle_id: str) -> float:
        """The vehicle's speedFactor (drawn once, at its insertion)."""
        got = self._speed_factor.get(vehicle_id)
        if got is None:
            got = self._speed_factor[vehicle_id] = self._session._api.vehicle.getSpeedFactor(vehicle_id)
        return got

    def lane_length(self, lane: str) -> float:
        """A lane's length (static: read once; the person and leader rules read it here too)."""
        got = self._lane_length_m.get(lane)
        if got is None:
            got = self._lane_length_m[lane] = self._session._api.lane.getLength(lane)
        return got

    def lane_after(self, internal_lane: str) -> str:
        """The lane after an internal lane (the next internal one of an internal junction, else the next
        normal lane: its one link's); '' at a dead end inside a junction. Static: read once."""
        got = self._lane_after.get(internal_lane)
        if got is None:
            links = self._session._api.lane.getLinks(internal_lane)
            got = self._lane_after[internal_lane] = (links[0][4] or links[0][0]) if links else ""
        return got

    def junction_limit(self, vehicle_id: str, speed_mps: float, dt_s: float,
                       commanded_mps: float | None = None) -> tuple[float | None, bool]:
        """(the highest speed SUMO's junction rules allow this vehicle next, or None when none binds;
        whether a junction foe is listed ahead, or a person is on the way: sumo/person_rules.py). Red (and yellow, where stopping is comfortable)
        lights, the end of a lane that does not continue and the vehicle's next stop give a stop
        speed, as SUMO computes it.

        Given the speed about to be commanded, the rules that cannot bind are not polled (the
        gate): every one of them (a light's stop line, a lane end, a slower lane, a yielding link,
        junction foes) lies at or beyond the end of the vehicle's current (non-internal) lane. The
        stop speeds are skipped when stopping short of that end (SUMO's own stop speed, which does
        not grow as the gap shrinks) still allows the command; the foes when the end is farther
        than JUNCTION_FOE_DISTANCE_M. The speed commanded is the same as without the gate
        (tests/test_junction_gate_sumo.py). The vehicle's next stop (sumo/stop_rules.py) is
        asked every time: it may lie on the current lane; beyond it, the same gate applies."""
        session = self._session
        v = session._api.vehicle
        read = session._read_now  # session.lane_and_position, without its call when perceive just read the vehicle
        if read is not None and read[0] == vehicle_id and read[1] is not None and read[2] is not None:
            lane, pos_m = read[1], read[2]
        else:
            lane, pos_m = session.lane_and_position(vehicle_id)
        length = None if lane.startswith(":") else (self._lane_length_m.get(lane) or self.lane_length(lane))
        to_end_m = None if length is None else length - pos_m
        gated = commanded_mps is not None and self.gate and to_end_m is not None
        limit = None
        beyond_allowed = gated and self._stop_allows(vehicle_id, speed_mps, to_end_m, commanded_mps)
        if not beyond_allowed:
            limit = self._stop_limit(vehicle_id, speed_mps, dt_s, lane, pos_m)
        decel = self._decel_mps2.get(vehicle_id) or self._decel(vehicle_id)  # the cached one, else asked (and cached)
        if self.idm_approach.applies(vehicle_id, dt_s):  # IDM's own approach to the lanes ahead (sumo/idm_approach.py)
            slower, links = self.idm_approach.limit_ahead(vehicle_id, speed_mps, dt_s), None
        elif to_end_m is not None and to_end_m > speed_mps * speed_mps / (2.0 * decel) + 2.0 * speed_mps * dt_s:
            slower, links = None, None  # _slower_lanes_limit's first test: the next lane is beyond braking distance
        else:
            slower, links = self._slower_lanes_limit(vehicle_id, speed_mps, dt_s, lane, to_end_m, pos_m)
        if slower is not None:
            limit = slower if limit is None else min(limit, slower)
        raw = session.raw  # libsumo's own calls, without their wrappers (sumo/connection.py raw_libsumo)
        stops = raw.vehicle_getStops(vehicle_id, 1) if raw is not None else v.getStops(vehicle_id, 1)
        for rule in (self.stops.next_stop_limit(vehicle_id, speed_mps, dt_s, lane, pos_m, beyond_allowed, stops)
                     if stops else None,  # no stop ahead: next_stop_limit's first test
                     self.arrival.limit(vehicle_id, speed_mps, dt_s, lane, pos_m)):
            if rule is not None:
                limit = rule if limit is None else min(limit, rule)
        persons = self.persons  # no person in the simulation: none on the way (person_on_path's first test)
        walker = bool(persons._active) and persons.person_on_path(vehicle_id, speed_mps, decel, dt_s, lane, pos_m, links)
        if gated and to_end_m > JUNCTION_FOE_DISTANCE_M:  # no junction within the foe distance
            self._yielding.discard(vehicle_id)  # as _minor_link_ahead on a non-internal lane
            return limit, walker or session.path_leaders.junction_foe(vehicle_id)
        if self._unregulated is not None and not self._unregulated:  # no unregulated junction: _foe_distance_m's
            foe_distance_m = JUNCTION_FOE_DISTANCE_M
        else:
            foe_distance_m = self._foe_distance_m(vehicle_id, lane, to_end_m)
        foe = (foe_distance_m > 0 and bool((raw.vehicle_getJunctionFoes if raw is not None else v.getJunctionFoes)(
            vehicle_id, foe_distance_m))) or self._minor_link_ahead(vehicle_id, lane, to_end_m, links)
        # SUMO's leader a junction foe (sumo/path_leaders.py): SUMO's safe speed yields to it as plain SUMO does
        return limit, foe or walker or session.path_leaders.junction_foe(vehicle_id)

    def track_approach(self, vehicle_id: str) -> None:
        """Keep the one piece of junction state of a vehicle that SUMO drove in this step (a truthful
        step, run/controller.py): whether it approached the junction ahead through a yielding link,
        which a later commanded step inside that junction reads (junction_limit's foe)."""
        lane, pos_m = self._session.lane_and_position(vehicle_id)
        if not lane.startswith(":"):  # inside a junction it keeps how it entered
            self._minor_link_ahead(vehicle_id, lane, self.lane_length(lane) - pos_m)

    def _foe_distance_m(self, vehicle_id: str, lane: str, to_end_m: float | None) -> float:
        """How far ahead getJunctionFoes may look: JUNCTION_FOE_DISTANCE_M, but short of the first
        unregulated junction on the route (SUMO crashes when the search reaches one:
        sumo/junction_types.py). An unregulated junction has no right of way, so its foes are none
        to yield to, as for SUMO's own vehicles; inside one, nothing is asked."""
        if self._unregulated is None:
            self._unregulated = self._read_unregulated()
        if not self._unregulated:
            return JUNCTION_FOE_DISTANCE_M
        v = self._session._api.vehicle
        route, k = v.getRoute(vehicle_id), v.getRouteIndex(vehicle_id)
        if lane.startswith(":"):  # internal lane ':J_i_k' of junction J, between route[k] and route[k + 1]
            if lane[1:].rsplit("_", 2)[0] in self._unregulated:
                return 0.0
            k += 1
            end_m = self.lane_length(route[k] + "_0") if k < len(route) else math.inf
        else:
            end_m = to_end_m
        # distance to the junction at the end of route[k]; internal lanes are not counted, so it is
        # never more than the true distance and the search stops short of the junction
        while k < len(route) and end_m < JUNCTION_FOE_DISTANCE_M:
            if self._junction_at_end(route[k]) in self._unregulated:
                return max(0.0, end_m - UNREGULATED_MARGIN_M)
            k += 1
            if k < len(route):
                end_m += self.lane_length(route[k] + "_0")
        return JUNCTION_FOE_DISTANCE_M

    def _junction_at_end(self, edge_id: str) -> str:
        got = self._to_junction.get(edge_id)
        if got is None:
            got = self._to_junction[edge_id] = self._session._api.edge.getToJunction(edge_id)
        return got

    def _read_unregulated(self) -> frozenset[str]:
        from sumo_attacks.sumo.junction_types import unregulated_junctions

        try:
            net_file = self._session._api.simulation.getOption("net-file")
        except Exception:  # noqa: BLE001 - an older SUMO or a connection without it: no junction is known
            return frozenset()
        return unregulated_junctions(net_file) if net_file else frozenset()

    def _stop_allows(self, vehicle_id: str, speed_mps: float, to_end_m: float, commanded_mps: float) -> bool:
        """Whether SUMO's stop speed short of the lane end (less the stop-line margin) still allows
        the command: then no light's stop line or lane end, all at or beyond it, can bind."""
        probe_m = to_end_m - TLS_STOP_MARGIN_M - GATE_PROBE_MARGIN_M
        raw = self._session.raw  # libsumo's own call, without its wrapper (sumo/connection.py raw_libsumo)
        if raw is not None:
            return raw.vehicle_getStopSpeed(vehicle_id, speed_mps, probe_m) >= commanded_mps
        return self._session._api.vehicle.getStopSpeed(vehicle_id, speed_mps, probe_m) >= commanded_mps

    def _stop_limit(self, vehicle_id: str, speed_mps: float, dt_s: float, lane: str, pos_m: float) -> float | None:
        """The stop speed for a red (or yellow) light ahead and for the end of a lane that does not continue."""
        v = self._session._api.vehicle
        raw = self._session.raw  # libsumo's own calls, without their wrappers (sumo/connection.py raw_libsumo)
        limit = None
        tls = raw.vehicle_getNextTLS(vehicle_id) if raw is not None else v.getNextTLS(vehicle_id)
        if tls:
            tls_id, link, dist_m, state = tls[0]
            state = self._lights.state_next_step(tls_id, link, state, dt_s)  # (sumo/tls_rules.py)
            if state in "rRuyY":
                stop = v.getStopSpeed(vehicle_id, speed_mps, dist_m - TLS_STOP_MARGIN_M)
                if state in "rRu" or stop >= speed_mps - self._decel(vehicle_id) * dt_s:
                    limit = stop
        for entry in (raw.vehicle_getBestLanes(vehicle_id) if raw is not None else v.getBestLanes(vehicle_id)):
            if entry[0] == lane:
                if not entry[4]:  # the lane ends ahead (a ramp, a lane drop): stop at its end unless changed
                    stop = v.getStopSpeed(vehicle_id, speed_mps, entry[1] - pos_m)
                    limit = stop if limit is None else min(limit, stop)
                break
        return limit

    def _slower_lanes_limit(self, vehicle_id: str, speed_mps: float, dt_s: float, lane: str,
                            to_end_m: float | None, pos_m: float) -> tuple[float | None, tuple | None]:
        """SUMO's braking for a slower lane ahead (a turn inside a junction, a ramp): the approach speed
        of core/approach.py to every slower lane within braking distance, as MSVehicle::planMove does;
        and the next links when it read them (None otherwise)."""
        v, lanes = self._session._api.vehicle, self._session._api.lane
        decel = self._decel(vehicle_id)
        horizon = speed_mps * speed_mps / (2.0 * decel) + 2.0 * speed_mps * dt_s
        floor = max(0.0, speed_mps - decel * dt_s)
        limit = factor = max_speed = None

        def approach(next_lane: str, distance_m: float) -> None:
            nonlocal limit, factor, max_speed
            if factor is None:
                factor, max_speed = self.speed_factor(vehicle_id), v.getMaxSpeed(vehicle_id)
            target = min(lanes.getMaxSpeed(next_lane) * factor, max_speed)
            if target < speed_mps:
                got = max(self.update.free_speed(vehicle_id, speed_mps, decel, distance_m, target, dt_s), floor)
                limit = got if limit is None else min(limit, got)

        if to_end_m is not None:
            seen = to_end_m
        else:
            # inside a junction getNextLinks starts at the end of the next normal lane (measured): the
            # junction's lanes still ahead and that lane (a slower edge after the junction) come first
            seen, here = self.lane_length(lane) - pos_m, lane
            while here.startswith(":") and seen <= horizon:
                here = self.lane_after(here)
                if not here:  # a dead end inside a junction: nothing beyond it
                    break
                approach(here, seen)
                seen += self.lane_length(here)
        if seen > horizon:  # the next lane is beyond braking distance: the loop below would stop at once
            return limit, None
        links = v.getNextLinks(vehicle_id)
        for link in links:
            if seen > horizon:
                break
            for next_lane in (link[4], link[0]):  # the internal lane through the junction, then the next lane
                if next_lane:
                    approach(next_lane, seen)
                    seen += self.lane_length(next_lane)
        return limit, links

    def _first_link(self, vehicle_id: str, lane: str):
        """The first link ahead of a vehicle on a normal lane, as getNextLinks()[0] gives it (None when
        there is none), read from the lane's links to the next edge of its route. Not getNextLinks: it
        asks whether each link is open for this vehicle, which draws from SUMO's random streams when
        its vType sets jmIgnoreFoeProb (measured: `truth` then changed plain SUMO's trajectories, in
        the steps SUMO drove itself). Where the lane does not lead there (getNextLinks then starts on
        the lane the vehicle is to change to) or leads there by links that differ in priority or
        state, getNextLinks is asked after all."""
        v = self._session._api.vehicle
        route, k = v.getRoute(vehicle_id), v.getRouteIndex(vehicle_id)
        if not 0 <= k < len(route) - 1:
            return None
        following = route[k + 1]
        found = [link for link in self._session._api.lane.getLinks(lane) if link[0].rsplit("_", 1)[0] == following]
        if not found or any((link[1], link[5]) != (found[0][1], found[0][5]) for link in found[1:]):
            links = v.getNextLinks(vehicle_id)
            return links[0] if links else None
        return found[0]

    def _minor_link_ahead(self, vehicle_id: str, lane: str, to_end_m: float | None, links=None) -> bool:
        """The next link, within JUNCTION_FOE_DISTANCE_M, must yield (a minor link, a permissive 'g'
        green). getJunctionFoes does not list the foes a yielding vehicle waits for (measured).
        `links`: the vehicle's next links of this step, when already read."""
        if to_end_m is None:  # inside the junction: still yielding if it entered through a minor link
            return vehicle_id in self._yielding
        self._yielding.discard(vehicle_id)
        if to_end_m > JUNCTION_FOE_DISTANCE_M:
            return False
        first = links[0] if links else self._first_link(vehicle_id, lane) if links is None else None
        if first is None:
            return False
        has_prio, state = first[1], first[5]
        if has_prio and state != "g":
            return False
        self._yielding.add(vehicle_id)
        return True
