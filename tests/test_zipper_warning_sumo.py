"""A run on a network with zipper junctions warns that commanded steps lose SUMO's zipper merging
speed (TraCI's setSpeed replaces it; docs/porting.md: 4 samples beyond decel, down to -7.13 m/s2, of
`truth --command-truth` at a 2-to-1 zipper merge, against none in plain SUMO)."""

from __future__ import annotations

import pytest

from generated_nets import netconvert_net, write_sumocfg
from sumo_attacks.cli import main
from sumo_attacks.sumo.junction_types import zipper_junctions

pytestmark = pytest.mark.sumo


def _merge(d, node_type: str):
    (d / "m.con.xml").write_text('<connections><connection from="AZ" to="ZB" fromLane="0" toLane="0"/>'
                                 '<connection from="AZ" to="ZB" fromLane="1" toLane="0"/></connections>')
    net = netconvert_net(d, "m", f'<node id="A" x="0" y="0"/><node id="Z" x="400" y="0" type="{node_type}"/>'
                                 '<node id="B" x="800" y="0"/>',
                         '<edge id="AZ" from="A" to="Z" numLanes="2" speed="27.78"/>'
                         '<edge id="ZB" from="Z" to="B" numLanes="1" speed="27.78"/>', "-x", "m.con.xml")
    (d / "f.rou.xml").write_text('<routes><route id="r" edges="AZ ZB"/>'
                                 '<flow id="f0" route="r" begin="0" end="20" period="2" departLane="0"/>'
                                 '<flow id="f1" route="r" begin="0" end="20" period="2" departLane="1"/></routes>')
    return net, write_sumocfg(d, net.name, "f.rou.xml", 30)


@pytest.mark.parametrize("node_type, attack, warns", [("zipper", "ba", True), ("zipper", "none", False),
                                                      ("priority", "ba", False)])
def test_a_zipper_network_warns_once(tmp_path, capsys, node_type, attack, warns):
    net, cfg = _merge(tmp_path, node_type)
    assert zipper_junctions(str(net)) == (frozenset({"Z"}) if node_type == "zipper" else frozenset())
    assert main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:0.5", "--window", "5:25",
                 "--seed", "1", "--no-fcd", "--out", str(tmp_path / "out")]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if "zipper junction" in line]
    assert len(warned) == (1 if warns else 0), warned
    if warns:
        assert "1 zipper junction(s) (Z)" in warned[0]
