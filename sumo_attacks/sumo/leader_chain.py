"""Reading one vehicle's true leader chain from the subscriptions (part of the one door to SUMO:
sumo/session.py's `perceive`, which documents what the chain is).

This runs for every attacked vehicle in every step of its window, so the common case is read
here without a Python call per chain vehicle: a vehicle subscribed before this step with the
variables it is read for is looked up in the step's one result set (Subscriptions.results's
fast path); a leader the vehicle also had in the step before, at a gap above 0, needs no overlap
check (OverlapLeaders.corrected's case without candidates); a leader on a normal lane is no
junction foe (PathLeaders.on_path's first test). Every other case takes the full path, and so
does a simulation someone else started (attach: sumo/subscriptions.py). The chain is the same
either way (tests/test_overlap_leaders_sumo.py, tests/test_junction_leaders_sumo.py).
"""

from __future__ import annotations

import math

from sumo_attacks.core.perception import Perception, VehicleState
from sumo_attacks.sumo.subscriptions import variables as _variables

_INF = math.inf


def perceive(session, vehicle_id: str, vehicles_ahead: int, lookahead_m: float) -> Perception | None:
    """SumoSession.perceive (its docstring); None when the vehicle has left."""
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
    step_results = subs.step_results
    overlap, path_leaders = session._overlap, session.path_leaders
    memory = None  # the overlap check's (leaders of the step before, of this step), once it is needed
    chain = []
    current = vehicle_id
    seen = {vehicle_id}
    for depth in range(vehicles_ahead + 1):
        last = depth == vehicles_ahead
        wanted = speed_only if last else with_leader
        have = subscribed.get(current)
        if fast and have is not None and current not in fresh and wanted <= have:
            used.add(current)
            if step_results is None:
                step_results = subs.all_results()
            results = step_results.get(current) or None
        else:
            results = read(current, wanted, lookahead_m)
            step_results = subs.step_results
        if results is None:
            if depth == 0:
                return None  # the attacked vehicle left (arrived, teleported away, removed)
            break  # a chain vehicle left within this step: the chain ends before it
        if depth == 0:
            session._read_now = (vehicle_id, results)  # watched: the session's lane_id, speed_cap_mps, ... read them
        sizes = static_m.get(current)
        min_gap, length = sizes if sizes is not None else session._static(current)
        if last:
            chain.append(VehicleState(current, results[speed_key], _INF, length))
            break  # the deepest one's leader is not searched
        found = results.get(leader_key)
        if memory is None:
            now = session._now_s
            memory = overlap.step_memory(now if now is not None else session.time_s)
        if found and found[0]:
            leader, gap = found[0], found[1]
        else:
            leader, gap = "", _INF
        before = memory[0].get(current)
        if gap < 0.0 or (before is not None and (not before or before == leader) and not (leader and gap == 0.0)):
            memory[1][current] = leader  # OverlapLeaders.corrected: nothing to check
        else:
            found = overlap.corrected(current, found, results)
        if found and found[0]:
            ahead_id = found[0]
            have = subscribed.get(ahead_id)
            if fast and have is not None and ahead_id not in fresh and speed_only <= have:
                used.add(ahead_id)
                if step_results is None:
                    step_results = subs.all_results()
                ahead = step_results.get(ahead_id) or None
            else:
                ahead = read(ahead_id, speed_only, lookahead_m)
                step_results = subs.step_results
            if ahead is not None:
                leader_lane = ahead.get(lane_key)
                if leader_lane is None or leader_lane.startswith(":"):  # perhaps a junction foe
                    found = path_leaders.on_path(current, results.get(lane_key), found, leader_lane, lookahead_m)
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
