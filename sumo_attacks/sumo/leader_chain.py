"""Reading one vehicle's true leader chain from the subscriptions (part of the one door to SUMO:
sumo/session.py's `perceive`, which documents what the chain is).

This runs for every attacked vehicle in every step of its window, so the common case is read
here without a Python call per chain vehicle: a vehicle subscribed before this step with the
variables it is read for is looked up in the step's one result set (Subscriptions.results's
fast path); a leader the vehicle also had in the step before, at a gap above 0, needs no overlap
check (OverlapLeaders.corrected's case without candidates); a leader on the vehicle's own lane is
SUMO's leader (PathLeaders.on_path's first tests: no junction foe, no closed link between them). Every other case takes the full path, and so
does a simulation someone else started (attach: sumo/subscriptions.py). The chain is the same
either way (tests/test_overlap_leaders_sumo.py, tests/test_junction_leaders_sumo.py).
"""

from __future__ import annotations

import math

from sumo_attacks.core.perception import Perception, VehicleState
from sumo_attacks.sumo.subscriptions import variables as _variables

_INF = math.inf


def perceive(session, vehicle_id: str, vehicles_ahead: int, lookahead_m: float) -> Perception | None:
    """SumoSession.perceive: the true leader chain of one vehicle, `vehicles_ahead` deep, as SUMO's own model
    follows it (an overlapping leader put back, a junction foe replaced by the leader on the vehicle's way),
    read from subscriptions (the vehicle watched from its first perception, chain vehicles while in a chain).
    chain[z] for z < vehicles_ahead carries its true gap; the deepest one only its speed (gap math.inf: no
    attack reads it, and searching its leader costs a lookup per step). None when it has left."""
    subs = session._subs
    subscribed = subs.subscribed
    if vehicle_id not in session._watched or vehicle_id not in subscribed:
        session.watch(vehicle_id, lookahead_m)
    names = _variables()
    with_leader, speed_only, speed_key, leader_key, lane_key = (names.with_leader, names.speed_only, names.speed,
                                                                names.leader, names.lane)
    read, static_m = subs.results, session._static_m
    fast = not session.adopted
    fresh, used = subs.fresh, subs.used
    step_results = subs.all_results() if fast else None  # the step's one result set (read once per step)
    overlap, path_leaders = session._overlap, session.path_leaders
    before_of = this_step = None  # the overlap check's leaders of the step before and of this step, once needed
    chain = []
    current = vehicle_id
    seen = {vehicle_id}
    for depth in range(vehicles_ahead + 1):
        last = depth == vehicles_ahead
        wanted = speed_only if last else with_leader
        have = subscribed.get(current)
        if fast and have is not None and current not in fresh and wanted <= have:
            used.add(current)
            results = step_results.get(current)
        else:
            results = read(current, wanted, lookahead_m)
        if not results:
            if depth == 0:
                return None  # the attacked vehicle left (arrived, teleported away, removed)
            break  # a chain vehicle left within this step: the chain ends before it
        if depth == 0:
            # watched: the session's lane_id, lane_and_position, speed_cap_mps, ... read these in this step
            session._read_now = (vehicle_id, results.get(lane_key), results.get(names.lane_position),
                                 results.get(names.allowed_speed))
        sizes = static_m.get(current)
        min_gap, length = sizes if sizes is not None else session._static(current)
        if last:
            chain.append(VehicleState(current, results[speed_key], _INF, length))
            break  # the deepest one's leader is not searched
        found = results.get(leader_key)
        if before_of is None:
            now = session._now_s
            before_of, this_step = overlap.step_memory(now if now is not None else session.time_s)
        before = before_of.get(current)
        if found and found[0]:
            leader = found[0]
            gap = found[1]
            if gap < 0.0 or (before is not None and (not before or before == leader) and gap != 0.0):
                this_step[current] = leader  # OverlapLeaders.corrected: nothing to check
            else:
                found = overlap.corrected(current, found, results)
        elif before is not None and not before:
            this_step[current] = ""  # no leader, nor in the step before: nothing to check
        else:
            found = overlap.corrected(current, found, results)
        if found and (ahead_id := found[0]):
            have = subscribed.get(ahead_id)
            if fast and have is not None and ahead_id not in fresh and speed_only <= have:
                used.add(ahead_id)
                ahead = step_results.get(ahead_id)
            else:
                ahead = read(ahead_id, speed_only, lookahead_m)
            if ahead:
                leader_lane, lane = ahead.get(lane_key), results.get(lane_key)
                if leader_lane is None or leader_lane != lane:  # perhaps a junction foe, or past a closed link
                    found = path_leaders.on_path(current, lane, found, leader_lane, lookahead_m)
        if not found or not found[0]:  # SUMO's (id, gap) has no id: no leader in range
            chain.append(VehicleState(current, results[speed_key], _INF, length))
            break
        # SUMO's gap minus the follower's minGap, bumper to bumper
        chain.append(VehicleState(current, results[speed_key], found[1] + min_gap, length))
        if found[0] in seen:
            break  # the chain went once around a loop
        current = found[0]
        seen.add(current)
    now = session._now_s
    return Perception(now if now is not None else session.time_s, tuple(chain))
