"""An IDM car's own approach to a slower lane ahead (sumo/idm_approach.py), against plain SUMO's IDM cars.

Lone IDM cars (no leader) on a 500 m edge at 14 m/s into a right turn whose internal lane has 3.90 m/s.
In plain SUMO (nothing commanded), the speed each one drives next must be the one the plug-in's own model
predicts from the step before: its free-road speed, capped by the junction rules (the approach to the
turn). Before, the approach was the generic one (brake to reach the limit where the lane begins, only
within braking distance): IDM's own brakes as for a standing car from as far as it looks, and within
the secure gap caps a car slower than the limit at it.
"""

from __future__ import annotations

import math

import pytest

from generated_nets import netconvert_net, write_sumocfg

pytestmark = pytest.mark.sumo


def test_the_own_model_predicts_plain_sumos_idm_approach_to_a_turn(tmp_path):
    from sumo_attacks.sumo.session import SumoSession

    netconvert_net(tmp_path, "n", '<node id="A" x="0" y="0"/><node id="B" x="500" y="0"/><node id="C" x="500" y="-500"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="14"/><edge id="BC" from="B" to="C" numLanes="1" speed="14"/>')
    (tmp_path / "r.rou.xml").write_text('<routes><vType id="car" carFollowModel="IDM" sigma="0" speedDev="0"/>'
                                        '<route id="r" edges="AB BC"/><flow id="f" type="car" route="r" begin="0" end="100" '
                                        'period="25" departSpeed="max"/></routes>')
    cfg = write_sumocfg(tmp_path, "n.net.xml", "r.rou.xml", 200)
    session = SumoSession("libsumo")
    session.start(["-c", str(cfg), "--no-step-log", "true"])
    v = session._api.vehicle
    bound = checked = 0
    try:
        while session.read_clock_s() < 180:
            session.begin_step(session.read_clock_s())
            dt = session.step_length_s
            predicted = {}
            for vid in v.getIDList():
                if v.getLaneID(vid) != "AB_0":
                    continue
                speed = v.getSpeed(vid)
                free = session.follow_speed(vid, speed, math.inf, speed, "", dt)
                limit, _ = session.junction_limit(vid, speed, dt)
                predicted[vid] = (free, limit)
            session.step()
            for vid, (free, limit) in predicted.items():
                if vid in v.getIDList():
                    expected = free if limit is None else min(free, limit)
                    assert v.getSpeed(vid) == pytest.approx(expected, abs=1e-6), (vid, session.read_clock_s(), free, limit)
                    checked += 1
                    bound += limit is not None and limit < free
    finally:
        session.close()
    assert checked > 300
    assert bound == checked  # the turn binds in every step on the edge: SUMO's IDM looks at it from 500 m
