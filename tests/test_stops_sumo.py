"""A taken-over vehicle keeps its stops: it brakes for its next bus stop or <stop> as SUMO plans it
(sumo/stop_rules.py `next_stop_limit`), queues behind the vehicles already at a bus stop, and a
vehicle parked off the road is SUMO's until it drives on (run/controller.py).

On a generated road: a bus stop on its second edge, a plain lane stop 10 m into that edge (braked
for on the first one, through getDrivingDistance), a parking area on a second route. With every step
commanded (`truth --command-truth`) the vehicles stop where plain SUMO stops them. Without the rule
they drove through the bus stop (ending at 330 m) and stopped as late as 992.8 m, at the end of the
road; under BA they also drove through the lane stop, to 582.7 m.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from generated_nets import netconvert_net, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo

BUS_STOP_M = (300.0, 330.0)  # on BC
ACC_LENGTH_M, ACC_MIN_GAP_M = 5.0, 2.5  # SUMO's default passenger car
LANE_STOP_M = 10.0  # on BC, so close after B that the vehicles brake for it on AB


@pytest.fixture(scope="module")
def road(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("stops")
    netconvert_net(d, "s", '<node id="A" x="0" y="0"/><node id="B" x="400" y="0"/><node id="C" x="1400" y="0"/>'
                           '<node id="D" x="400" y="400"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="16.67"/><edge id="BC" from="B" to="C" numLanes="1" speed="16.67"/>'
                   '<edge id="BD" from="B" to="D" numLanes="1" speed="13.89"/>')
    (d / "s.add.xml").write_text(
        f'<additional><busStop id="bs" lane="BC_0" startPos="{BUS_STOP_M[0]:g}" endPos="{BUS_STOP_M[1]:g}"/>'
        '<parkingArea id="pa" lane="BD_0" startPos="100" endPos="160" roadsideCapacity="3"/></additional>')
    (d / "s.rou.xml").write_text(
        '<routes><vType id="acc" carFollowModel="ACC" sigma="0"/><vType id="car" sigma="0"/>'
        '<route id="r" edges="AB BC"/><route id="p" edges="AB BD"/>'
        '<flow id="bus" type="acc" route="r" begin="0" end="150" period="7" departSpeed="max">'
        '<stop busStop="bs" duration="15"/></flow>'
        '<flow id="car" type="car" route="r" begin="2" end="150" period="7" departSpeed="max">'
        f'<stop lane="BC_0" endPos="{LANE_STOP_M:g}" duration="3"/></flow>'
        '<flow id="park" type="car" route="p" begin="3" end="150" period="14" departSpeed="max">'
        '<stop parkingArea="pa" duration="20"/></flow></routes>')
    return write_sumocfg(d, "s.net.xml", "s.rou.xml", 300, additional="s.add.xml")


def _stops(path: Path) -> dict[tuple[str, str], tuple[float, float, str]]:
    """(vehicle, stopping place or lane) -> (position, start time, parking) of each stop SUMO reports."""
    out = {}
    for info in ET.parse(path).getroot().iter("stopinfo"):
        place = info.get("busStop") or info.get("parkingArea") or info.get("lane")
        out[(info.get("id"), place)] = (float(info.get("pos")), float(info.get("started")), info.get("parking"))
    return out


def _run(cfg: Path, out: Path, attack: str, *extra: str) -> dict:
    stops = out.parent / f"{out.name}-stops.xml"
    code = main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:1", "--window", "10:280",
                 "--seed", "3", *extra, "--out", str(out), "--", "--stop-output", str(stops)])
    assert code == 0, f"{attack}: exit code {code}"
    return _stops(stops)


def test_commanded_vehicles_stop_where_plain_sumo_stops_them(road, tmp_path):
    plain = _run(road, tmp_path / "plain", "none")
    commanded = _run(road, tmp_path / "commanded", "truth", "--command-truth")
    at_bus_stop = [k for k in plain if k[1] == "bs"]
    assert len(at_bus_stop) >= 10 and any(k[1] == "BC_0" for k in plain)
    early = {k: v for k, v in plain.items() if v[1] < 240}  # later ones may not have started by the end when a queue moved
    assert set(early) <= set(commanded)
    exact = 0
    for key, (pos_m, started_s, _) in early.items():
        got_pos_m, got_started_s, _ = commanded[key]
        if key[1] == "bs":  # inside the stop; where in its queue follows from the car-following's own path
            assert BUS_STOP_M[0] <= got_pos_m <= BUS_STOP_M[1] + 0.01, key
            exact += got_pos_m == pytest.approx(pos_m, abs=0.5)
        elif key[1] == "BC_0":
            assert got_pos_m == pytest.approx(LANE_STOP_M, abs=0.01), key
        assert got_started_s == pytest.approx(started_s, abs=5.0), key
    assert exact >= 0.8 * sum(1 for k in early if k[1] == "bs")


@pytest.mark.parametrize("attack", ["ba", "dpda"])
def test_an_attack_does_not_drive_through_a_stop(attack, road, tmp_path):
    stops = _run(road, tmp_path / attack, attack)
    at_bus_stop = [pos for (vid, place), (pos, _, _) in stops.items() if place == "bs"]
    at_lane_stop = [pos for (vid, place), (pos, _, _) in stops.items() if place == "BC_0"]
    assert len(at_bus_stop) >= 10 and len(at_lane_stop) >= 10
    assert max(at_bus_stop) <= BUS_STOP_M[1] + 0.01
    # braked for on the edge before it (getDrivingDistance): a stop 10 m after the junction
    assert LANE_STOP_M - 1.0 <= min(at_lane_stop) and max(at_lane_stop) <= LANE_STOP_M + 0.01
    if attack == "ba":  # blind to the leader, it still queues where SUMO's last free place is: a minGap behind the bus there
        queued = BUS_STOP_M[1] - ACC_LENGTH_M - ACC_MIN_GAP_M
        assert sum(1 for pos in at_bus_stop if abs(pos - queued) < 0.02) >= 2


def test_a_parked_vehicle_is_sumos_until_it_drives_on(road, tmp_path):
    stops = _run(road, tmp_path / "parked", "ba")
    parked = [k for k, (_, _, parking) in stops.items() if k[1] == "pa" and parking == "1"]
    assert len(parked) >= 5  # taken over on the road, parked, driven on: the run did not fail
