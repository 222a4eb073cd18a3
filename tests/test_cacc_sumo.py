"""The pure CACC law (sumo_attacks/core/cacc.py) against SUMO 1.28's own carFollowModel="CACC".

A leader driven through a sinusoidal speed profile and then a step down, four CACC followers on
a straight road, truthful data, 0.1 s steps. From SUMO's state at each step (own speed and
acceleration, gap, leader speed) the pure law predicts each follower's next speed; SUMO's own
next speed is the reference. Tolerance (docs/cacc.md): the control mode always agrees, half the steps
agree to 1e-6 m/s and none differs by more than 1e-3 m/s (measured: 3.4e-4 m/s at most).
"""

from __future__ import annotations

import math

import pytest

from sumo_attacks.core.cacc import SPEED_CONTROL, CaccInput, CaccParams, cacc_command
from sumo_attacks.sumo.platoon_road import LEADER_ID, PlatoonLayout, platoon_routes_xml, write_straight_net

pytestmark = pytest.mark.sumo

DT_S = 0.1


def _sumo_trajectories(tmp_path, params: CaccParams, followers: int, duration_s: float):
    import libsumo

    layout = PlatoonLayout(3000.0, 40.0, followers, 20.0, params)
    net = write_straight_net(3000.0, 40.0, tmp_path / "road.net.xml")
    routes = tmp_path / "platoon.rou.xml"
    routes.write_text(platoon_routes_xml(layout), encoding="utf-8")
    libsumo.start(["sumo", "-n", str(net), "-r", str(routes), "--step-length", f"{DT_S}", "--no-step-log", "true",
                   "--collision.action", "warn", "--collision.mingap-factor", "0", "--no-warnings", "true"])
    ids = (LEADER_ID,) + layout.follower_ids
    rows = []
    try:
        libsumo.simulationStep()
        while libsumo.simulation.getTime() < duration_s:
            t = libsumo.simulation.getTime()
            libsumo.vehicle.setSpeed(LEADER_ID, 20.0 + 5.0 * math.sin(2 * math.pi * t / 20.0) if t < 100 else 10.0)
            state = {}
            for vid in ids:
                state[vid] = (libsumo.vehicle.getSpeed(vid), libsumo.vehicle.getAcceleration(vid),
                              libsumo.vehicle.getLeader(vid, 250.0), libsumo.vehicle.getParameter(vid, "caccVehicleMode"))
            rows.append(state)
            libsumo.simulationStep()
    finally:
        libsumo.close()
    return ids, rows


def test_pure_cacc_law_predicts_sumo_cacc_steps(tmp_path):
    params = CaccParams(headway_s=0.6, max_speed_mps=40.0)
    ids, rows = _sumo_trajectories(tmp_path, params, followers=4, duration_s=110.0)
    control = {vid: SPEED_CONTROL for vid in ids}
    errors, mode_mismatches = [], 0
    for now, after in zip(rows, rows[1:]):
        for i, vid in enumerate(ids[1:], start=1):
            speed, accel, leader, _ = now[vid]
            if leader is None:
                continue
            x = CaccInput(speed, accel, leader[1], now[ids[i - 1]][0], 40.0)
            command = cacc_command(params, x, DT_S, control[vid])
            control[vid] = command.control
            errors.append(abs(command.speed_mps - after[vid][0]))
            mode_mismatches += command.mode != after[vid][3]
    assert len(errors) > 3000
    assert mode_mismatches == 0
    assert sum(e < 1e-6 for e in errors) / len(errors) >= 0.5
    assert max(errors) < 1e-3
