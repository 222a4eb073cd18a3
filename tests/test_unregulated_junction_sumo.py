"""A taken-over vehicle near an unregulated junction (sumo/junction_types.py, sumo/own_model.py).

SUMO 1.26-1.28 crash (SIGSEGV) in vehicle.getJunctionFoes when the search reaches an unregulated
junction, such as netgenerate's spider centre; the junction rules therefore stop the search short
of one. These tests read the junction types from net files, and run the attacks that take
vehicles over on a spider network: the run finishes, and `truth` leaves no collision that plain
SUMO does not have.
"""

from __future__ import annotations

import gzip

import pytest

from generated_nets import spider
from sumo_attacks.cli import main
from sumo_attacks.sumo.junction_types import unregulated_junctions


def test_unregulated_junctions_are_read_from_plain_and_gzip_net_files(tmp_path):
    text = ('<net>\n<junction id="A" type="priority" x="0"/>\n<junction type="unregulated" id="B_1" x="1">\n'
            '<request index="0"/></junction>\n<junction id="C" x="2" type = "unregulated"/>\n'
            '<junction id=":A_0_0" type="internal"/>\n<edge id="e" type="unregulated"/>\n</net>\n')
    plain = tmp_path / "n.net.xml"
    plain.write_text(text)
    packed = tmp_path / "n.net.xml.gz"
    packed.write_bytes(gzip.compress(text.encode()))
    assert unregulated_junctions(str(plain)) == {"B_1", "C"}
    assert unregulated_junctions(str(packed)) == {"B_1", "C"}
    assert unregulated_junctions(str(tmp_path / "missing.net.xml")) == frozenset()


@pytest.mark.sumo
def test_attacks_run_on_a_spider_network_with_an_unregulated_centre(tmp_path):
    cfg = spider(tmp_path)
    assert unregulated_junctions(str(tmp_path / "net.net.xml")), "netgenerate's spider centre is unregulated"
    outcome = {}
    for attack in ("none", "truth", "ba"):
        # the CLI runs SUMO in a child process: a crash is exit code 1, not a dead test session
        code = main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:0.5", "--window", "5:140",
                     "--seed", "7", "--no-fcd", "--command-truth", "--out", str(tmp_path / attack)])
        assert code == 0, f"{attack}: exit code {code}"  # SIGSEGV in getJunctionFoes before the fix
        lines = (tmp_path / attack / "collisions.csv").read_text().splitlines()
        outcome[attack] = len(lines) - 1
    assert outcome["truth"] <= outcome["none"]  # the takeover alone adds no collision
    assert outcome["ba"] > outcome["truth"]  # the attack does
