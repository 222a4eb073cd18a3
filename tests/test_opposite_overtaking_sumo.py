"""Overtaking on the opposite-direction lane (netconvert --opposites.guess, lcOpposite): while a
target overtakes there, SUMO drives it (sumo/opposite_lanes.py), so the commanded truth drives
plain SUMO's trajectories.

A 1.5 km two-lane rural road (one lane each way), flows of cars and slow trucks each way; the cars
overtake the trucks. Before, the controller commanded an overtaking car with TraCI's leader on the opposite lane,
an oncoming vehicle it had already passed: the car braked where plain SUMO accelerated it, and
the cars' trajectories parted (several vehicles arrived at other times).
"""

from __future__ import annotations

import pytest

from fcd_samples import speed_and
from generated_nets import netconvert_net, write_sumocfg
from sumo_attacks.run.runner import run_settings

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def road(tmp_path_factory):
    d = tmp_path_factory.mktemp("opposite")
    netconvert_net(d, "ru", '<node id="A" x="0" y="0"/><node id="B" x="1500" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="25"/><edge id="BA" from="B" to="A" numLanes="1" speed="25"/>',
                   "--opposites.guess", "true", "--no-turnarounds", "true")
    (d / "ru.rou.xml").write_text(
        '<routes><vType id="car" sigma="0" speedDev="0" accel="2.6" decel="4.5" maxSpeed="27" lcOpposite="1"/>'
        '<vType id="slow" sigma="0" speedDev="0" accel="1.0" decel="4" maxSpeed="15" length="12" vClass="truck"/>'
        '<route id="e" edges="AB"/><route id="w" edges="BA"/>'
        '<flow id="ec" type="car" route="e" begin="0" end="200" vehsPerHour="500" departSpeed="max"/>'
        '<flow id="es" type="slow" route="e" begin="0" end="200" vehsPerHour="120" departSpeed="max"/>'
        '<flow id="wc" type="car" route="w" begin="0" end="200" vehsPerHour="300" departSpeed="max"/>'
        '<flow id="ws" type="slow" route="w" begin="0" end="200" vehsPerHour="80" departSpeed="max"/></routes>')
    return write_sumocfg(d, "ru.net.xml", "ru.rou.xml", 350)


def test_an_overtaking_target_is_driven_by_sumo(road, tmp_path):
    common = {"sumocfg": str(road), "targets": "type:car", "window": "0:345"}
    plain = run_settings({**common, "attack": "none"}, tmp_path / "plain")
    truth = run_settings({**common, "attack": "truth", "command_truth": True}, tmp_path / "truth")
    a, b = speed_and(plain.out_dir / "fcd.csv", "vehicle_lane", str), speed_and(truth.out_dir / "fcd.csv", "vehicle_lane", str)
    assert len(truth.attacked) > 40
    overtaking = [k for k, (_, lane) in a.items() if k[0].startswith("ec") and lane.startswith("BA")]
    assert len(overtaking) > 100  # eastbound cars did drive on the opposite lane, overtaking
    assert set(a) == set(b)  # the same vehicles in every step
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= 1e-6
    assert truth.summary["commands"] > 1000  # commanded everywhere but on the opposite lane
