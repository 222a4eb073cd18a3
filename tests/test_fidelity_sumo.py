"""Porting fidelity (issue 11): on a user's network the attack, not the plug-in, causes what is measured.

The networks are generated here, small enough for seconds per run: a 3x3 traffic-light grid
(netgenerate, randomTrips), a motorway with an on-ramp that ends and trucks (netconvert from
hand-written nodes and edges), a straight road for trajectory comparison and a one-junction
traffic light. All at 1 s steps. `none` is plain SUMO (nothing is commanded) with the same target
draw; `truth` takes the same vehicles over and feeds them the truth.
"""

from __future__ import annotations

import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest

from generated_nets import netconvert_net, write_onramp_highway, write_sumocfg
from sumo_attacks.run.runner import run_settings
from sumo_attacks.sumo.fcd import iter_fcd

pytestmark = pytest.mark.sumo

SPEED_TOLERANCE = 0.02  # taken-over vehicles' mean speed within 2 % of plain SUMO's (issue 11)
TRAJECTORY_TOLERANCE_MPS = 0.05  # own-model trajectories within 0.05 m/s of plain SUMO's (issue 11)


def _binary(name: str) -> str:
    from sumolib import checkBinary

    return checkBinary(name)


def _sumocfg(folder: Path, net: str, routes: str, end_s: float, additional: str = "") -> Path:
    return write_sumocfg(folder, net, routes, end_s, additional, step_length_s=1)


@pytest.fixture(scope="module")
def tls_grid(tmp_path_factory) -> Path:
    """netgenerate 3x3 traffic-light grid, 150 m blocks, 1 lane; 150 randomTrips vehicles in 300 s; sigma 0."""
    d = tmp_path_factory.mktemp("tls_grid")
    subprocess.run([_binary("netgenerate"), "--grid", "--grid.number", "3", "--grid.length", "150", "--default.lanenumber", "1",
                    "--tls.guess", "true", "--default-junction-type", "traffic_light", "-o", "grid.net.xml"],
                   cwd=d, check=True, capture_output=True)
    import sumo

    random_trips = Path(sumo.__file__).parent / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "grid.net.xml", "-b", "0", "-e", "300", "-p", "2", "--seed", "42",
                    "-r", "grid.rou.xml", "-o", "grid.trips.xml"], cwd=d, check=True, capture_output=True)
    (d / "det.add.xml").write_text('<additional><vType id="DEFAULT_VEHTYPE" sigma="0" speedDev="0"/></additional>')
    return _sumocfg(d, "grid.net.xml", "grid.rou.xml", 600, "det.add.xml")


@pytest.fixture(scope="module")
def onramp_highway(tmp_path_factory) -> Path:
    """A 2-lane motorway, an on-ramp joining a 3-lane section whose right lane ends; Krauss cars and trucks, sigma 0."""
    d = tmp_path_factory.mktemp("onramp")
    write_onramp_highway(d, flow_end_s=240)
    return _sumocfg(d, "hw.net.xml", "hw.rou.xml", 400)


def _run(cfg: Path, out: Path, attack: str, **settings):
    # the command path, for the truth too (--command-truth): by default its steps would be SUMO's own
    return run_settings({"sumocfg": str(cfg), "attack": attack, "seed": 7, "targets": "fraction:0.3", "window": "0:300",
                         "command_truth": True, **settings}, out)


def _during(result):
    (during,) = [m for m in result.targeted_metrics if m.phase == "during"]
    return during


@pytest.fixture(scope="module")
def grid_runs(tls_grid, tmp_path_factory):
    d = tmp_path_factory.mktemp("grid_runs")
    return {a: _run(tls_grid, d / a, a) for a in ("none", "truth", "ba")}


@pytest.fixture(scope="module")
def highway_runs(onramp_highway, tmp_path_factory):
    d = tmp_path_factory.mktemp("highway_runs")
    return {a: _run(onramp_highway, d / a, a) for a in ("none", "truth", "ba")}


@pytest.mark.parametrize("runs", ["grid_runs", "highway_runs"])
def test_truth_has_the_collisions_and_speed_of_plain_sumo(runs, request):
    runs = request.getfixturevalue(runs)
    plain, truth = runs["none"], runs["truth"]
    assert truth.attacked and set(truth.attacked) <= set(plain.summary["targeted"])
    assert len(plain.collisions) == 0
    assert len(truth.collisions) == 0
    v_plain, v_truth = _during(plain).v_avg_mps, _during(truth).v_avg_mps
    assert abs(v_truth - v_plain) <= SPEED_TOLERANCE * v_plain, (v_plain, v_truth)


@pytest.mark.parametrize("runs", ["grid_runs", "highway_runs"])
def test_blinding_still_causes_collisions_in_excess_of_the_truth_control(runs, request):
    runs = request.getfixturevalue(runs)
    excess = len(runs["ba"].collisions) - len(runs["truth"].collisions)
    assert excess > 0


# ------------------------------------------------------------------ own model: trajectories

@pytest.fixture(scope="module")
def straight_road(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("straight")
    netconvert_net(d, "st", '<node id="A" x="0" y="0"/><node id="B" x="1500" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="30"/>')
    return d


def _straight_cfg(folder: Path, car_following: str) -> Path:
    """A truck that stops 20 s at 700 m and cars behind it of one car-following model; no randomness."""
    d = folder / car_following
    d.mkdir()
    (d / "st.rou.xml").write_text(
        f'<routes><vType id="car" carFollowModel="{car_following}" sigma="0" speedDev="0" accel="2.6" decel="4.5" maxSpeed="33"/>'
        f'<vType id="lead" carFollowModel="Krauss" sigma="0" speedDev="0" length="12" accel="1.1" decel="4" maxSpeed="22"/>'
        '<route id="r" edges="AB"/>'
        '<vehicle id="L" type="lead" route="r" depart="0" departSpeed="0"><stop lane="AB_0" endPos="700" duration="20"/></vehicle>'
        + "".join(f'<vehicle id="c{i}" type="car" route="r" depart="{3 + 3 * i}" departSpeed="max"/>' for i in range(6))
        + "</routes>")
    return _sumocfg(d, str(folder / "st.net.xml"), "st.rou.xml", 200)


def _speeds(fcd: Path) -> dict[tuple[str, float], float]:
    return {(s.vehicle_id, s.time_s): s.speed_mps for s in iter_fcd(fcd)}


@pytest.mark.parametrize("car_following", ["Krauss", "IDM", "ACC", "CACC"])
def test_own_model_takeover_follows_plain_sumo_trajectories(car_following, straight_road, tmp_path):
    cfg = _straight_cfg(straight_road, car_following)
    spec = "type:car"
    plain = run_settings({"sumocfg": str(cfg), "attack": "none", "targets": spec, "window": "0:200"}, tmp_path / "plain")
    taken = run_settings({"sumocfg": str(cfg), "attack": "truth", "targets": spec, "window": "0:200", "follow_model": "own",
                          "command_truth": True},
                         tmp_path / "truth")
    assert len(taken.attacked) == 6
    a, b = _speeds(plain.out_dir / "fcd.csv"), _speeds(taken.out_dir / "fcd.csv")
    cars = [k for k in a if k[0].startswith("c")]
    assert len(cars) > 300 and set(cars) <= set(b)
    worst = max(abs(a[k] - b[k]) for k in cars)
    assert worst <= TRAJECTORY_TOLERANCE_MPS, worst
    assert max(a[k] for k in cars) > 20 and min(a[k] for k in cars) < 1  # the cars both cruised and queued


# ------------------------------------------------------------------ a red light on one junction

@pytest.fixture(scope="module")
def one_light(tmp_path_factory) -> Path:
    """A cross with a traffic light whose approach from the west is red from t = 0 to 60 s."""
    d = tmp_path_factory.mktemp("one_light")
    netconvert_net(d, "x", '<node id="W" x="-400" y="0"/><node id="C" x="0" y="0" type="traffic_light"/>'
                           '<node id="E" x="300" y="0"/><node id="N" x="0" y="300"/><node id="S" x="0" y="-300"/>',
                   '<edge id="WC" from="W" to="C" speed="16.67"/><edge id="CE" from="C" to="E" speed="16.67"/>'
                   '<edge id="NC" from="N" to="C" speed="16.67"/><edge id="CS" from="C" to="S" speed="16.67"/>',
                   "--no-turnarounds", "true")
    from sumolib.net import readNet

    logic = readNet(str(d / "x.net.xml"), withPrograms=True).getTLS("C")
    size = len(logic.getConnections())
    # every link of the west approach red, the others green, for 60 s; then all green
    west = {c[2] for c in logic.getConnections() if c[0].getEdge().getID() == "WC"}
    red = "".join("r" if i in west else "G" for i in range(size))
    (d / "tls.add.xml").write_text(f'<additional><tlLogic id="C" type="static" programID="red" offset="0">'
                                   f'<phase duration="60" state="{red}"/><phase duration="60" state="{"G" * size}"/>'
                                   f'</tlLogic></additional>')
    (d / "x.rou.xml").write_text('<routes><vType id="car" sigma="0" speedDev="0"/><route id="r" edges="WC CE"/>'
                                 '<vehicle id="ego" type="car" route="r" depart="0" departSpeed="max"/></routes>')
    return _sumocfg(d, "x.net.xml", "x.rou.xml", 120, "tls.add.xml")


@pytest.mark.parametrize("attack", ["truth", "ba"])
def test_taken_over_vehicle_stops_at_a_red_light_its_attack_does_not_hide(attack, one_light, tmp_path):
    result = run_settings({"sumocfg": str(one_light), "attack": attack, "targets": "ids:ego", "window": "0:120",
                           "command_truth": True},
                          tmp_path / attack)
    assert result.attacked == ("ego",) or list(result.attacked) == ["ego"]
    rows = defaultdict(list)
    for s in iter_fcd(result.out_dir / "fcd.csv"):
        rows[s.vehicle_id].append(s)
    ego = rows["ego"]
    during_red = [s for s in ego if s.time_s < 60]
    assert all(s.lane == "WC_0" for s in during_red)  # never entered the junction on red
    assert min(s.speed_mps for s in during_red) < 0.1  # it stopped (the road is clear: only the light stops it)
    # as SUMO brakes for red: within the vType's decel (4.5 m/s^2), not SUMO's last-moment hard stop of speed mode bit 4
    decel = max(a.speed_mps - b.speed_mps for a, b in zip(during_red, during_red[1:]))
    assert 1.0 < decel <= 4.5 + 1e-6, decel
    assert any(s.lane == "CE_0" for s in ego)  # and went on at green
