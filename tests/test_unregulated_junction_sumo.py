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

import subprocess
import sys
from pathlib import Path

from generated_nets import binary, spider, write_sumocfg
from sumo_attacks.cli import main
from sumo_attacks.sumo.junction_types import unregulated_junctions


def test_unregulated_junctions_are_read_from_plain_and_gzip_net_files(tmp_path):
    text = ('<net>\n<junction id="A" type="priority" x="0"/>\n<junction type="unregulated" id="B_1" x="1">\n'
            '<request index="0"/></junction>\n<junction id="C" x="2" type = "unregulated"/>\n'
            '<junction id=":A_0_0" type="internal"/>\n<edge id="e" type="unregulated"/>\n'
            '<junction id="T" type="traffic_light_unregulated" x="3"/>\n<junction id="L" type="traffic_light" x="4"/>\n</net>\n')
    plain = tmp_path / "n.net.xml"
    plain.write_text(text)
    packed = tmp_path / "n.net.xml.gz"
    packed.write_bytes(gzip.compress(text.encode()))
    assert unregulated_junctions(str(plain)) == {"B_1", "C", "T"}
    assert unregulated_junctions(str(packed)) == {"B_1", "C", "T"}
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


@pytest.mark.sumo
def test_attacks_run_on_a_grid_of_traffic_light_unregulated_junctions(tmp_path):
    """A light and no further rules: getJunctionFoes crashes there as at an unregulated junction
    (SIGSEGV in the run's child before the fix, for every attack that commands a step)."""
    import sumo

    subprocess.run([binary("netgenerate"), "--grid", "--grid.number", "3", "--grid.length", "150",
                    "--default-junction-type", "traffic_light_unregulated", "-o", "g.net.xml"], cwd=tmp_path, check=True,
                   capture_output=True)
    random_trips = Path(sumo.__file__).parent / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "g.net.xml", "-b", "0", "-e", "100", "-p", "2", "--seed", "1",
                    "-r", "g.rou.xml", "-o", "g.trips.xml", "--validate"], cwd=tmp_path, check=True, capture_output=True)
    cfg = write_sumocfg(tmp_path, "g.net.xml", "g.rou.xml", 150)
    assert len(unregulated_junctions(str(tmp_path / "g.net.xml"))) == 9
    for attack in ("truth", "ba"):
        code = main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:0.5", "--window", "10:100",
                     "--seed", "1", "--no-fcd", "--command-truth", "--out", str(tmp_path / attack)])
        assert code == 0, f"{attack}: exit code {code}"
