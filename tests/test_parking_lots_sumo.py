"""A commanded vehicle parks in the lot SUMO gives it (sumo/parking_lots.py), not at the parking
area's end.

On a generated road: an on-road parking area (the vehicles stay on their lane) with three roadside
lots ending at 120, 140 and 160 m, on a two-lane edge, and ACC cars (SUMO's safe speed, which
plans the stop at the lot itself, stays off for them in a commanded step) that park there 20 s.
Plain SUMO parks the first three at 120, 140 and 160 m. Before the rule the commanded cars braked
for the area's end: `truth --command-truth` parked all three at 160 m, and BA's cars stopped
short of the lots too (at 159.77 and 159.53 m, on no lot).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from generated_nets import netconvert_net, sumo_release, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo

LOT_ENDS_M = (120.0, 140.0, 160.0)


@pytest.fixture(scope="module")
def road(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("parking_lots")
    netconvert_net(d, "p", '<node id="A" x="0" y="0"/><node id="B" x="300" y="0"/><node id="C" x="700" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="16.67"/>'
                   '<edge id="BC" from="B" to="C" numLanes="2" speed="16.67"/>')
    (d / "p.add.xml").write_text('<additional><parkingArea id="pa" lane="BC_0" startPos="100" endPos="160" '
                                 'roadsideCapacity="3" onRoad="true"/></additional>')
    (d / "p.rou.xml").write_text(
        '<routes><vType id="acc" sigma="0" carFollowModel="ACC"/><route id="r" edges="AB BC"/>'
        '<flow id="f" type="acc" route="r" begin="0" end="120" period="9" departSpeed="max">'
        '<stop parkingArea="pa" duration="20"/></flow></routes>')
    return write_sumocfg(d, "p.net.xml", "p.rou.xml", 200, additional="p.add.xml")


def _parked(cfg: Path, out: Path, attack: str, *extra: str, sumo: tuple[str, ...] = ()) -> dict[str, float]:
    """vehicle -> where it parked (its first stop there)."""
    stops = out.parent / f"{out.name}-stops.xml"
    code = main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:1", "--window", "1:200",
                 "--seed", "3", *extra, "--out", str(out), "--", "--stop-output", str(stops), *sumo])
    assert code == 0, f"{attack}: exit code {code}"
    parked: dict[str, float] = {}
    for info in ET.parse(stops).getroot().iter("stopinfo"):
        parked.setdefault(info.get("id"), float(info.get("pos")))
    return parked


@pytest.mark.parametrize("sumo", [(), ("--parking.maneuver", "true")], ids=["plain", "maneuver"])
def test_a_commanded_vehicle_parks_in_the_lot_plain_sumo_gives_it(sumo, road, tmp_path):
    plain = _parked(road, tmp_path / "plain", "none", sumo=sumo)
    first = ["f.0", "f.1", "f.2", "f.3", "f.4", "f.5"]  # until the area is first full
    assert [plain[v] for v in first[:3]] == list(LOT_ENDS_M)
    commanded = _parked(road, tmp_path / "commanded", "truth", "--command-truth", sumo=sumo)
    assert [commanded.get(v) for v in first] == [plain[v] for v in first]


def test_an_attacked_vehicle_parks_in_a_lot(road, tmp_path):
    parked = _parked(road, tmp_path / "ba", "ba")
    assert len(parked) >= 10
    off_lot = {v: pos for v, pos in parked.items() if min(abs(pos - end) for end in LOT_ENDS_M) > 0.01}
    assert not off_lot


def test_an_included_on_road_area_spelled_t_on_a_one_lane_edge(tmp_path):
    """An on-road area nobody can pass (one lane) fills from its downstream end; its onRoad given as
    "t" (one of SUMO's booleans) in a file the additional file includes. Before, an included area
    was not read (commanded cars parked 0.16 and 0.22 m off its lots), and "t" was taken for
    off-road (no commanded car parked in the area at all)."""
    d = tmp_path
    netconvert_net(d, "p", '<node id="A" x="0" y="0"/><node id="B" x="300" y="0"/><node id="C" x="700" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="16.67"/>'
                   '<edge id="BC" from="B" to="C" numLanes="1" speed="16.67"/>')
    (d / "lots").mkdir()
    (d / "lots" / "pa.xml").write_text('<additional><parkingArea id="pa" lane="BC_0" startPos="100" endPos="160" '
                                       'roadsideCapacity="3" onRoad="t"/></additional>')
    (d / "p.add.xml").write_text('<additional><include href="lots/pa.xml"/></additional>')
    (d / "p.rou.xml").write_text(
        '<routes><vType id="acc" sigma="0" carFollowModel="ACC"/><route id="r" edges="AB BC"/>'
        '<flow id="f" type="acc" route="r" begin="0" end="120" period="9" departSpeed="max">'
        '<stop parkingArea="pa" duration="20"/></flow></routes>')
    cfg = write_sumocfg(d, "p.net.xml", "p.rou.xml", 200, additional="p.add.xml")
    plain = _parked(cfg, tmp_path / "plain", "none")
    first = ["f.0", "f.1", "f.2", "f.3", "f.4", "f.5"]
    # SUMO 1.28 fills such an area from its downstream end, 1.26 from its first lot (parking_lots._advances)
    assert [plain[v] for v in first[:3]] == ([160.0] * 3 if sumo_release() >= (1, 28, 0) else [120.0] * 3)
    commanded = _parked(cfg, tmp_path / "commanded", "truth", "--command-truth")
    assert [commanded.get(v) for v in first] == [plain[v] for v in first]
