"""A taken-over vehicle still brakes for pedestrians (sumo/person_rules.py): for one walking on its
lane ahead (a road without a sidewalk) and for one on a crossing its way through a junction crosses.
TraCI lists neither as a leader or a junction foe, so before the rule a commanded step under speed
mode 24 drove through them: `truth --command-truth` of ACC cars hit 7 pedestrians on the road, where
plain SUMO keeps them at walking speed behind each one (3.84 m/s against 13.67), and 1 on a crossing
of the junction; BA's Krauss cars hit 2 on the road.
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from generated_nets import netconvert_net, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo


def _routes(d: Path, model: str, vehicles: str, persons: str) -> None:
    (d / "r.rou.xml").write_text(f'<routes><vType id="car" carFollowModel="{model}" sigma="0" speedDev="0"/>'
                                 f'{vehicles}{persons}</routes>')


@pytest.fixture(scope="module")
def road(tmp_path_factory) -> Path:
    """A 1 km road without a sidewalk, too narrow to pass a pedestrian; a person walks on it every 25 s."""
    d = tmp_path_factory.mktemp("road")
    netconvert_net(d, "n", '<node id="A" x="0" y="0"/><node id="B" x="500" y="0"/><node id="C" x="1000" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="13.89" width="2.4"/>'
                   '<edge id="BC" from="B" to="C" numLanes="1" speed="13.89" width="2.4"/>')
    return d


@pytest.fixture(scope="module")
def crossing(tmp_path_factory) -> Path:
    """A priority junction with sidewalks and crossings on every arm; pedestrians cross the main road
    every 4 s, cars drive straight through every 6 s."""
    d = tmp_path_factory.mktemp("crossing")
    arms = [("A", 0, 0, 10), ("C", 600, 0, 10), ("N", 300, 100, 1), ("S", 300, -100, 1)]
    nodes = '<node id="B" x="300" y="0" type="priority"/>' + "".join(
        f'<node id="{n}" x="{x}" y="{y}"/>' for n, x, y, _ in arms)
    edges = "".join(f'<edge id="{a}B" from="{a}" to="B" numLanes="1" speed="13.89" priority="{p}" sidewalkWidth="2"/>'
                    f'<edge id="B{a}" from="B" to="{a}" numLanes="1" speed="13.89" priority="{p}" sidewalkWidth="2"/>'
                    for a, _, _, p in arms)
    netconvert_net(d, "n", nodes, edges, "--crossings.guess", "true")
    return d


def _run(d: Path, model: str, attack: str, *extra: str, road: bool) -> tuple[list[dict], float]:
    """(the collisions, the targets' during-window V_avg) of one run, every vehicle targeted."""
    if road:
        _routes(d, model, '<flow id="v" type="car" begin="0" end="100" period="20" departSpeed="max" from="AB" to="BC"/>',
                '<personFlow id="p" begin="0" end="100" period="25"><walk from="AB" to="BC" departPos="100"/></personFlow>')
        end, fraction = 250, "fraction:1"
    else:
        _routes(d, model, '<flow id="v" type="car" begin="0" end="200" period="6" departSpeed="max" from="AB" to="BC"/>',
                '<personFlow id="p" begin="0" end="200" period="4"><walk from="NB" to="BS"/></personFlow>')
        end, fraction = 260, "fraction:0.5"
    cfg = write_sumocfg(d, "n.net.xml", "r.rou.xml", end)
    out = d / f"{model}-{attack}-{'-'.join(extra)}"
    code = main(["run", "--sumocfg", str(cfg), "--attack", attack, *extra, "--targets", fraction, "--window", f"0:{end}",
                 "--seed", "7", "--out", str(out), "--", "--collision.check-junctions", "true"])
    assert code == 0
    with open(out / "collisions.csv", newline="") as f:
        collisions = list(csv.DictReader(f))
    with open(out / "metrics.csv", newline="") as f:
        v_avg = next(float(r["v_avg_mps"]) for r in csv.DictReader(f) if r["group"] == "targeted" and r["phase"] == "during")
    return collisions, v_avg


def test_commanded_acc_cars_stay_behind_a_pedestrian_on_the_road(road):
    plain, plain_v = _run(road, "ACC", "none", road=True)
    commanded, commanded_v = _run(road, "ACC", "truth", "--command-truth", road=True)
    assert plain == [] and plain_v < 5.0  # plain SUMO's cars walk behind the pedestrians
    assert commanded == []
    assert commanded_v == pytest.approx(plain_v, rel=0.01)


def test_blinded_cars_do_not_run_over_a_pedestrian_on_the_road(road):
    collisions, _ = _run(road, "Krauss", "ba", road=True)
    assert not [c for c in collisions if c["victim"].startswith("p.")]


def test_commanded_acc_cars_brake_for_pedestrians_on_a_crossing(crossing):
    plain, plain_v = _run(crossing, "ACC", "none", road=False)
    commanded, commanded_v = _run(crossing, "ACC", "truth", "--command-truth", road=False)
    assert plain == []
    assert commanded == []
    assert commanded_v == pytest.approx(plain_v, rel=0.005)
