"""perceive's common case is read without a Python call per chain vehicle (sumo/leader_chain.py): the
chain it reads is the one of the full path (every read through Subscriptions.results, every leader
through OverlapLeaders.corrected and PathLeaders.on_path), step by step, on a grid whose all-way stops
put junction foes and vehicles partly inside the junction ahead of the vehicles read."""

from __future__ import annotations

import math

import pytest

from generated_nets import one_lane_grid
from sumo_attacks.core.perception import Perception, VehicleState
from sumo_attacks.sumo.session import SumoSession
from sumo_attacks.sumo.subscriptions import variables

pytestmark = pytest.mark.sumo

LOOKAHEAD_M = 200.0


def _full_path(session: SumoSession, vehicle_id: str, vehicles_ahead: int) -> Perception | None:
    """The chain as perceive read it before its common case was inlined: each step through the full calls."""
    names = variables()
    read = session._subs.results
    chain, current, seen = [], vehicle_id, {vehicle_id}
    for depth in range(vehicles_ahead + 1):
        last = depth == vehicles_ahead
        results = read(current, names.speed_only if last else names.with_leader, LOOKAHEAD_M)
        if results is None:
            if depth == 0:
                return None
            break
        min_gap, length = session._static(current)
        found = None if last else session._overlap.corrected(current, results.get(names.leader), results)
        if found and found[0] and (ahead := read(found[0], names.speed_only, LOOKAHEAD_M)) is not None:
            found = session.path_leaders.on_path(current, results.get(names.lane), found, ahead.get(names.lane), LOOKAHEAD_M)
        if not found or not found[0]:
            chain.append(VehicleState(current, results[names.speed], math.inf, length))
            break
        chain.append(VehicleState(current, results[names.speed], found[1] + min_gap, length))
        if found[0] in seen:
            break
        current = found[0]
        seen.add(current)
    return Perception(session.time_s, tuple(chain))


def test_the_inlined_chain_is_the_full_paths_chain(tmp_path):
    cfg = one_lane_grid(tmp_path, "allway_stop", 'sigma="0" speedDev="0"')
    session = SumoSession("libsumo")
    session.start(["-c", str(cfg), "--no-step-log", "true", "--end", "150"])
    compared = foes = overlaps = 0
    try:
        while session.expected_vehicles() > 0 and session.read_clock_s() < 150:
            session.step()
            session.begin_step(session.read_clock_s())
            for vid in sorted(session.vehicle_ids())[::2]:  # every other vehicle: the rest are chain vehicles
                fast = session.perceive(vid, 3, LOOKAHEAD_M)
                assert fast == _full_path(session, vid, 3), (session.time_s, vid)
                compared += fast is not None
                foes += session.path_leaders.junction_foe(vid)
            overlaps += sum(1 for vid, leader in session._overlap._this.items() if leader != session._overlap._last.get(vid, leader))
    finally:
        session.close()
    assert compared > 2000
    assert foes > 20  # junction foes replaced by the leader on the way (PathLeaders.on_path's full path)
    assert overlaps > 20  # leaders that changed from the step before (OverlapLeaders.corrected's full path)
