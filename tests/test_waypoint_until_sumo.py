"""A taken-over vehicle that would pass a waypoint before its `until` waits at the waypoint's end, as
SUMO has it wait (sumo/stop_rules.py `_early_waypoint_limit`).

On a generated road: a waypoint at 5 m/s from 500 to 600 m with an `until` that every other car
reaches early (30 or 60 s after it departs), a second one without. ACC cars: their commanded steps
keep SUMO's safe speed off, so only the rule brakes them. Plain SUMO stops each early car at the
range's end (600 to 601.8 m) until `until`. Before the rule, `truth --command-truth` drove them on
through the range and SUMO held them where they were at `until`'s planning, up to 823.7 m (V_avg
+7.2 % against plain SUMO; after: +2.2 %, the ACC cars' own state, docs/porting.md), and BA's
cars to 676.3 m.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from generated_nets import netconvert_net, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo

RANGE_END_M = 600.0


@pytest.fixture(scope="module")
def road(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("waypoint_until")
    netconvert_net(d, "w", '<node id="A" x="0" y="0"/><node id="B" x="1000" y="0"/><node id="C" x="2000" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="25"/><edge id="BC" from="B" to="C" numLanes="1" speed="25"/>')
    cars = "".join(
        f'<vehicle id="v{i}" type="acc" route="r" depart="{6 * i}" departSpeed="max">'
        f'<stop lane="AB_0" startPos="500" endPos="600" speed="5" until="{6 * i + (60 if i % 2 else 30)}"/>'
        '<stop lane="BC_0" startPos="15" endPos="115" speed="5"/></vehicle>' for i in range(8))
    (d / "w.rou.xml").write_text('<routes><vType id="acc" sigma="0" speedDev="0" carFollowModel="ACC"/>'
                                 f'<route id="r" edges="AB BC"/>{cars}</routes>')
    return write_sumocfg(d, "w.net.xml", "w.rou.xml", 200)


def _waits(cfg: Path, out: Path, attack: str, *extra: str) -> dict[str, tuple[float, float]]:
    """vehicle -> (where its first waypoint ended, when), from SUMO's stop output."""
    stops = out.parent / f"{out.name}-stops.xml"
    code = main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:1", "--window", "1:200",
                 "--seed", "1", *extra, "--out", str(out), "--", "--stop-output", str(stops)])
    assert code == 0, f"{attack}: exit code {code}"
    return {info.get("id"): (float(info.get("pos")), float(info.get("ended")))
            for info in ET.parse(stops).getroot().iter("stopinfo") if info.get("lane") == "AB_0"}


def test_plain_sumo_holds_an_early_car_at_the_waypoints_end(road, tmp_path):
    plain = _waits(road, tmp_path / "plain", "none")
    early = [v for v in plain if int(v[1:]) % 2]
    assert len(early) == 4
    for v in early:
        assert RANGE_END_M <= plain[v][0] <= RANGE_END_M + 2.0 and plain[v][1] >= 6 * int(v[1:]) + 60


@pytest.mark.parametrize("attack", ["truth", "ba"])
def test_a_commanded_car_waits_at_the_waypoints_end(attack, road, tmp_path):
    extra = ("--command-truth",) if attack == "truth" else ()
    waits = _waits(road, tmp_path / attack, attack, *extra)
    assert len(waits) == 8
    far = {v: pos for v, (pos, _) in waits.items() if not RANGE_END_M <= pos <= RANGE_END_M + 3.0}
    assert not far
