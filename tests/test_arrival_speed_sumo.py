"""A taken-over vehicle with an arrivalSpeed arrives at it, as SUMO has it (sumo/arrival_rule.py).

On a generated road: ACC cars (their commanded steps keep SUMO's safe speed off) that arrive at
300 m of the second edge at 0 m/s, and others at 200 m at 5 m/s. Plain SUMO brakes them to that
speed there. Before the rule `truth --command-truth` drove them through their arrival at the
lane's 25 m/s (V_avg +12.1 % against plain SUMO); with it the commanded truth writes plain SUMO's
trajectories.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from generated_nets import netconvert_net, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo

ARRIVAL_MPS = {"s0": 0.0, "s5": 5.0}


@pytest.fixture(scope="module")
def road(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("arrival")
    netconvert_net(d, "a", '<node id="A" x="0" y="0"/><node id="B" x="600" y="0"/><node id="C" x="1200" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="25"/><edge id="BC" from="B" to="C" numLanes="1" speed="25"/>')
    (d / "a.rou.xml").write_text(
        '<routes><vType id="acc" sigma="0" speedDev="0" carFollowModel="ACC"/><route id="r" edges="AB BC"/>'
        '<flow id="s0" type="acc" route="r" begin="0" end="100" period="8" departSpeed="max" arrivalPos="300" arrivalSpeed="0"/>'
        '<flow id="s5" type="acc" route="r" begin="3" end="100" period="8" departSpeed="max" arrivalPos="200" arrivalSpeed="5"/>'
        '</routes>')
    return write_sumocfg(d, "a.net.xml", "a.rou.xml", 200)


def _run(cfg: Path, out: Path, *extra: str) -> tuple[dict[str, float], float]:
    """(vehicle -> the speed of its last FCD sample, the targets' during-window V_avg)."""
    code = main(["run", "--sumocfg", str(cfg), "--attack", "truth", "--targets", "fraction:1", "--window", "1:200",
                 "--seed", "1", *extra, "--out", str(out)])
    assert code == 0
    last: dict[str, float] = {}
    with open(out / "fcd.csv", newline="") as f:
        for row in csv.DictReader(f, delimiter=";"):
            if row["vehicle_id"]:  # a step without vehicles is a row of empty cells
                last[row["vehicle_id"]] = float(row["vehicle_speed"])
    with open(out / "metrics.csv", newline="") as f:
        v_avg = next(float(r["v_avg_mps"]) for r in csv.DictReader(f) if r["group"] == "targeted" and r["phase"] == "during")
    assert json.loads((out / "run.json").read_text())["commands"] > 500 or not extra
    return last, v_avg


def test_a_commanded_vehicle_arrives_at_its_arrival_speed(road, tmp_path):
    plain_last, plain_v = _run(road, tmp_path / "plain")
    last, v_avg = _run(road, tmp_path / "commanded", "--command-truth")
    assert len(last) >= 20
    for vehicle, speed in last.items():
        # the last sample is the step before it leaves: SUMO's approach to arrivalSpeed, one step short
        assert speed == pytest.approx(plain_last[vehicle], abs=0.01), vehicle
        assert speed <= ARRIVAL_MPS[vehicle.partition(".")[0]] + 5.0, vehicle
    assert v_avg == pytest.approx(plain_v, rel=1e-3)


@pytest.fixture(scope="module")
def road_variants(tmp_path_factory) -> Path:
    """The same road; cars arriving at the centre of their last edge (arrivalPos="center") and on the
    route's first edge (arrivalEdge="0"), given in a file the route file includes (SUMO reads it in place)."""
    d = tmp_path_factory.mktemp("arrival_variants")
    netconvert_net(d, "a", '<node id="A" x="0" y="0"/><node id="B" x="600" y="0"/><node id="C" x="1200" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="25"/><edge id="BC" from="B" to="C" numLanes="1" speed="25"/>')
    (d / "more").mkdir()
    (d / "more" / "flows.xml").write_text(
        '<routes><flow id="c0" type="acc" route="r" begin="0" end="100" period="8" departSpeed="max" arrivalPos="center" arrivalSpeed="0"/>'
        '<flow id="e0" type="acc" route="r" begin="3" end="100" period="8" departSpeed="max" arrivalEdge="0" arrivalPos="300" arrivalSpeed="0"/></routes>')
    (d / "a.rou.xml").write_text('<routes><vType id="acc" sigma="0" speedDev="0" carFollowModel="ACC"/><route id="r" edges="AB BC"/>'
                                 '<include href="more/flows.xml"/></routes>')
    return write_sumocfg(d, "a.net.xml", "a.rou.xml", 200)


def test_arrival_at_the_centre_on_an_arrival_edge_from_an_included_file(road_variants, tmp_path):
    """Before, the rule knew neither the included file nor "center" nor arrivalEdge: the commanded
    cars drove through their arrival at 25 m/s (V_avg +6.2 % for "center", +18.3 % for arrivalEdge)."""
    plain_last, plain_v = _run(road_variants, tmp_path / "plain")
    last, v_avg = _run(road_variants, tmp_path / "commanded", "--command-truth")
    assert {v.partition(".")[0] for v in last} == {"c0", "e0"}
    for vehicle, speed in last.items():  # FCD speeds are rounded to 0.01 m/s
        assert speed == pytest.approx(plain_last[vehicle], abs=0.02), vehicle
        assert speed <= 5.0, vehicle
    assert v_avg == pytest.approx(plain_v, rel=1e-3)
