"""A taken-over vehicle keeps its waypoints (a <stop> with a speed: SUMO drives the stop's range at
that speed, sumo/stop_rules.py `waypoint_limit`).

On a generated road: a waypoint at 5 m/s on the first edge, 500 to 600 m, and one on the second
edge from 15 m, so close after the junction that the vehicles brake for it on the first edge
(through getDrivingDistance). Plain SUMO drives every sample inside both ranges at 5 m/s. Without
the rule BA's vehicles, blind to their leaders and so commanded without SUMO's safe speed, drove
the first range at up to 25 m/s (the lane's limit).
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from generated_nets import netconvert_net, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo

WAYPOINT_MPS = 5.0
RANGES_M = {"AB_0": (500.0, 600.0), "BC_0": (15.0, 115.0)}
SAMPLE_EPS_M = 0.01  # the sample that arrives at startPos is the step driven before the range


@pytest.fixture(scope="module")
def road(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("waypoints")
    netconvert_net(d, "w", '<node id="A" x="0" y="0"/><node id="B" x="1000" y="0"/><node id="C" x="2000" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="25"/><edge id="BC" from="B" to="C" numLanes="1" speed="25"/>')
    stops = "".join(f'<stop lane="{lane}" startPos="{a:g}" endPos="{b:g}" speed="{WAYPOINT_MPS:g}"/>'
                    for lane, (a, b) in RANGES_M.items())
    (d / "w.rou.xml").write_text(
        '<routes><vType id="car" sigma="0" speedDev="0"/><route id="r" edges="AB BC"/>'
        f'<flow id="f" type="car" route="r" begin="0" end="80" period="6" departSpeed="max">{stops}</flow></routes>')
    return write_sumocfg(d, "w.net.xml", "w.rou.xml", 250, step_length_s=1.0)


def _in_ranges(cfg: Path, out: Path, attack: str, *extra: str) -> tuple[list[float], int]:
    """(the speeds of every FCD sample inside a waypoint's range, the run's commands)."""
    code = main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:1", "--window", "1:250",
                 "--seed", "1", *extra, "--out", str(out)])
    assert code == 0, f"{attack}: exit code {code}"
    speeds = []
    with open(out / "fcd.csv", newline="") as f:
        for row in csv.DictReader(f, delimiter=";"):
            span = RANGES_M.get(row["vehicle_lane"])
            if span and span[0] + SAMPLE_EPS_M < float(row["vehicle_pos"]) <= span[1]:
                speeds.append(float(row["vehicle_speed"]))
    import json

    return speeds, json.loads((out / "run.json").read_text())["commands"]


def test_plain_sumo_drives_the_waypoints_at_their_speed(road, tmp_path):
    speeds, _ = _in_ranges(road, tmp_path / "plain", "none")
    assert len(speeds) > 200 and max(speeds) == pytest.approx(WAYPOINT_MPS, abs=0.01)


@pytest.mark.parametrize("attack", ["ba", "fa", "truth"])
def test_a_commanded_vehicle_drives_the_waypoints_at_their_speed(attack, road, tmp_path):
    extra = ("--command-truth",) if attack == "truth" else ()
    speeds, commands = _in_ranges(road, tmp_path / attack, attack, *extra)
    assert commands > 100, commands  # the vehicles were commanded, not left to SUMO
    assert len(speeds) > 200 and max(speeds) <= WAYPOINT_MPS + 0.01, max(speeds)
