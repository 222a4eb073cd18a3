"""The session's TraCI vehicle subscriptions (part of the one door to SUMO, sumo/session.py).

The controller reads only the attacked vehicles and the vehicles of their leader chains, and a ring
run's FCD recording (sumo/fleet.py) every vehicle, through TraCI subscriptions: SUMO fills the
results once per step (no per-vehicle polling of the fleet), and a new subscription returns its
values at once, so a vehicle can join a chain in the step it is first seen. SUMO merges the
subscriptions of one vehicle, so each vehicle has one, grown to every variable anyone asked for.

A vehicle stays subscribed while it is watched (the session's controller vehicles), read in the
step before (chain vehicles), or kept (the recording's, until it leaves); the others are dropped at
the start of each step.

On a simulation someone else started (attach) nothing is subscribed: the values are asked, once per
vehicle and step, over libsumo and traci alike. A subscription of ours would change the user's own:
  * SUMO merges the subscriptions of one vehicle into one, and the later subscribe sets its begin and
    end: ours would widen a user's time-limited subscription to the vehicle's whole trip;
  * every vehicle we subscribed would appear among the user's getAllSubscriptionResults (over traci
    the results are the connection's, not the caller's), holding only our variables;
  * a subscribed VAR_LEADER carries one look-ahead per vehicle, the user's or ours;
  * libsumo raises `Vehicle '...' is not known` from every later simulationStep once a subscribed
    vehicle is removed with vehicle.remove (plain libsumo does it too), so a subscription of ours
    would turn the user's own remove of a target into a broken run.
Asking costs a call per variable (in-process over libsumo; a round trip over traci, where a vehicle
is first looked up in the step's vehicle list, so that SUMO prints no error line of its own for one
the user's script removed).
"""

from __future__ import annotations

import bisect

from sumo_attacks.sumo.connection import traci_constants


class Variables:
    """The subscribed variable sets, made once (traci.constants is imported with the backend)."""

    def __init__(self, tc):
        self.watched = frozenset((tc.VAR_SPEED, tc.VAR_ALLOWED_SPEED, tc.VAR_LEADER, tc.VAR_LANE_ID, tc.VAR_LANEPOSITION))
        # a chain vehicle's lane tells a junction foe from a leader on the follower's way (sumo/path_leaders.py)
        self.with_leader = frozenset((tc.VAR_SPEED, tc.VAR_LEADER, tc.VAR_LANE_ID))
        self.speed_only = frozenset((tc.VAR_SPEED, tc.VAR_LANE_ID))
        self.speed, self.leader = tc.VAR_SPEED, tc.VAR_LEADER
        self.allowed_speed, self.lane, self.lane_position = tc.VAR_ALLOWED_SPEED, tc.VAR_LANE_ID, tc.VAR_LANEPOSITION


_VARIABLES: Variables | None = None


def variables() -> Variables:
    global _VARIABLES
    if _VARIABLES is None:
        _VARIABLES = Variables(traci_constants())
    return _VARIABLES


class Subscriptions:
    def __init__(self, session):
        self.session = session  # its _api, _errors, backend and adopted are read when used (set by start/adopt)
        self.subscribed: dict[str, frozenset[int]] = {}  # vehicle id -> the variables subscribed for it
        self.used: set[str] = set()  # chain vehicles read since the last step
        self.step_results: dict | None = None  # every subscription's results of this step, one call
        self.fresh: set[str] = set()  # (re)subscribed since the step: not in step_results yet
        self.kept: list[str] = []  # subscribed until they leave, by id as a string
        self.kept_set: set[str] = set()
        self._kept_ids: tuple[str, ...] | None = None  # tuple(kept), rebuilt when it changes
        self._polls: dict[str, dict] = {}  # attach: this step's values asked, by vehicle
        self._lookahead_m: dict[str, float] = {}  # attach: how far each vehicle's leader is searched
        self._driving: frozenset[str] | None = None  # attach over traci: this step's vehicle ids, once asked

    @property
    def polled(self) -> bool:
        """attach: values asked, never subscribed (the module's docstring)."""
        return self.session.adopted

    def new_step(self) -> None:
        self.step_results = None
        self.fresh = set()
        if self._polls:
            self._polls = {}
        self._driving = None

    def subscribe(self, vehicle_id: str, variables: frozenset[int], lookahead_m: float) -> None:
        session, tc = self.session, traci_constants()
        have = self.subscribed.get(vehicle_id, frozenset())
        if variables <= have:
            return
        wanted = have | variables
        if self.polled:
            self._ask(vehicle_id, wanted, lookahead_m)  # raises when the vehicle is gone, as subscribe does
            self.subscribed[vehicle_id] = wanted
            return
        params = {}
        if tc.VAR_LEADER in wanted:
            params[tc.VAR_LEADER] = lookahead_m if session.backend == "libsumo" else ("d", lookahead_m)
        session._api.vehicle.subscribe(vehicle_id, sorted(wanted), parameters=params)
        self.subscribed[vehicle_id] = wanted
        self.fresh.add(vehicle_id)

    def results_of(self, vehicle_id: str) -> dict:
        """This step's results of one subscribed vehicle ({} when it has left).

        One getAllSubscriptionResults call per step serves every vehicle; a vehicle subscribed
        since the step returns its values at once, through its own call.
        """
        if self.polled:
            try:
                return self._ask(vehicle_id, self.subscribed.get(vehicle_id, frozenset()))
            except self.session._errors:  # it has left (arrived, removed by the user's script)
                return {}
        if vehicle_id in self.fresh:
            return self.session._api.vehicle.getSubscriptionResults(vehicle_id)
        found = self.step_results
        if found is None:
            found = self.all_results()
        return found.get(vehicle_id) or {}

    def _ask(self, vehicle_id: str, variables: frozenset[int], lookahead_m: float | None = None) -> dict:
        """attach: the values of `variables` asked now (kept for the step), in the form a subscription
        returns them (no leader: ('', -1.0)); raises the backend's error when the vehicle has left. The
        leader is searched as far as the vehicle's look-ahead (the last one given for it)."""
        if lookahead_m is None:
            lookahead_m = self._lookahead_m.get(vehicle_id, 0.0)
        elif traci_constants().VAR_LEADER in variables:
            self._lookahead_m[vehicle_id] = lookahead_m
        got = self._polls.get(vehicle_id)
        if got is None:
            if self.session.backend != "libsumo" and self._gone(vehicle_id):
                raise self.session._errors[0](f"Vehicle '{vehicle_id}' is not known")
            got = self._polls[vehicle_id] = {}
        missing = [var for var in variables if var not in got]
        if missing:
            v, tc = self.session._api.vehicle, traci_constants()
            getters = {tc.VAR_SPEED: v.getSpeed, tc.VAR_ALLOWED_SPEED: v.getAllowedSpeed, tc.VAR_LANE_ID: v.getLaneID,
                       tc.VAR_LANEPOSITION: v.getLanePosition}
            for var in sorted(missing):
                if var == tc.VAR_LEADER:
                    found = v.getLeader(vehicle_id, lookahead_m)
                    got[var] = found if found else ("", -1.0)
                else:
                    got[var] = getters[var](vehicle_id)
        return got

    def _gone(self, vehicle_id: str) -> bool:
        """Whether a vehicle is missing from this step's vehicle list (asked once per step)."""
        if self._driving is None:
            self._driving = frozenset(self.session._api.vehicle.getIDList())
        return vehicle_id not in self._driving

    def has_left(self, vehicle_id: str) -> bool:
        """attach: whether a vehicle read before has left the simulation although no arrived list said so
        (the user's script removed it: SUMO lists it as arrived at once, in the step the plug-in does not
        read)."""
        if not self.polled:
            return False
        if self.session.backend != "libsumo":
            return self._gone(vehicle_id)
        try:
            self._ask(vehicle_id, frozenset((traci_constants().VAR_SPEED,)))
            return False
        except self.session._errors:
            return True

    def all_results(self) -> dict:
        """Every subscription's results of this step: one getAllSubscriptionResults call per step."""
        if self.step_results is None:
            self.step_results = self.session._api.vehicle.getAllSubscriptionResults()
        return self.step_results

    def results(self, vehicle_id: str, variables: frozenset[int], lookahead_m: float) -> dict | None:
        """Subscribe (or grow) and read one vehicle that is read in this step; None when it has left."""
        if self.polled:
            try:
                got = self._ask(vehicle_id, variables, lookahead_m)
            except self.session._errors:  # it has left (arrived, removed by the user's script)
                self.subscribed.pop(vehicle_id, None)
                return None
            self.subscribed[vehicle_id] = self.subscribed.get(vehicle_id, frozenset()) | variables
            self.used.add(vehicle_id)
            return got
        have = self.subscribed.get(vehicle_id)
        if have is not None and variables <= have and vehicle_id not in self.fresh:
            # the common case, read per vehicle and step: subscribed before this step, nothing to add
            self.used.add(vehicle_id)
            found = self.step_results
            if found is None:
                found = self.all_results()
            return found.get(vehicle_id) or None
        try:
            self.subscribe(vehicle_id, variables, lookahead_m)
        except self.session._errors:  # the vehicle is no longer in the simulation (removed, vanished)
            self.subscribed.pop(vehicle_id, None)
            return None
        self.used.add(vehicle_id)
        return self.results_of(vehicle_id) or None

    def forget_left(self, vehicle_id: str) -> None:
        """A vehicle that left: SUMO has dropped its subscription (an unsubscribe would make SUMO answer
        with an error line of its own), so it is only forgotten here."""
        self.subscribed.pop(vehicle_id, None)
        self._lookahead_m.pop(vehicle_id, None)

    def unsubscribe(self, vehicle_id: str) -> None:
        self._lookahead_m.pop(vehicle_id, None)
        if self.subscribed.pop(vehicle_id, None) is None or self.polled:
            return  # attach: nothing subscribed (the module's docstring)
        try:
            self.session._api.vehicle.unsubscribe(vehicle_id)
        except self.session._errors:  # the vehicle has already left: SUMO dropped its subscription
            pass

    def drop_unused(self, watched: set[str]) -> None:
        """Unsubscribe the vehicles neither watched, kept nor read in the step before."""
        if len(self.subscribed) > len(self.kept_set):  # else every subscribed vehicle is kept
            kept, used = self.kept_set, self.used
            unused = [v for v in self.subscribed if v not in used and v not in watched and v not in kept]
            if unused:
                present = {} if self.polled else self.all_results()  # a vehicle that left has no results: SUMO dropped its subscription
                for vid in unused:
                    if vid in present:
                        self.unsubscribe(vid)
                    else:
                        self.forget_left(vid)
        self.used = set()

    # kept vehicles (the fleet's recording) ------------------------------------------------------
    def keep(self, vehicle_id: str, variables: frozenset[int], lookahead_m: float) -> None:
        try:
            self.subscribe(vehicle_id, variables, lookahead_m)
        except self.session._errors:  # it left before we saw it
            return
        if vehicle_id not in self.kept_set:
            self.kept_set.add(vehicle_id)
            bisect.insort(self.kept, vehicle_id)
            self._kept_ids = None

    def let_go(self, vehicle_id: str) -> None:
        if vehicle_id in self.kept_set:
            self.kept_set.discard(vehicle_id)
            self.kept.remove(vehicle_id)
            self._kept_ids = None

    def kept_values(self, pick) -> tuple[tuple[str, ...], list]:
        """(ids, [pick(results), ...]) of every kept vehicle with this step's results, by id as a string.

        `pick` takes a vehicle's values out of its results (an itemgetter); a vehicle whose results
        lack one (none seen in SUMO) or that left within the step is left out. `ids` is the same tuple
        object from step to step while the kept vehicles stay the same."""
        api = self.session._api
        found, fresh = self.all_results(), self.fresh
        if self._kept_ids is None:
            self._kept_ids = tuple(self.kept)
        if not fresh:  # the common step: every kept vehicle's results are in the one call's
            try:
                return self._kept_ids, list(map(pick, map(found.__getitem__, self._kept_ids)))
            except KeyError:  # a vehicle without results, or without a variable: the slow way
                pass
        ids, values = [], []
        for vid in self._kept_ids:
            results = api.vehicle.getSubscriptionResults(vid) if vid in fresh else found.get(vid)
            if results:
                try:
                    values.append(pick(results))
                except KeyError:
                    continue
                ids.append(vid)
        ids = tuple(ids)
        return (self._kept_ids if ids == self._kept_ids else ids), values
