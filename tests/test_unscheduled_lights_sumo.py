"""A light whose next switch is not fixed in advance is not predicted (sumo/tls_rules.py
`LightPhases.state_next_step`): a rail crossing's open phase ends "now" in every step (SUMO re-decides it
each step, and it stays open until a train comes), and an actuated light's green may be extended
past getNextSwitch. Reading the program's next phase there made commanded cars brake for a yellow
that never came: `truth --command-truth` at an open rail crossing drove the cars' V_avg from plain
SUMO's 11.87 m/s down to 6.18 (Krauss) and from 11.08 to 2.92 (IDM); on a 4x4 actuated grid it was
3.1 % faster than plain SUMO. Fixed-time lights keep the prediction (a car waiting at red starts in
the step the light turns green).
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from generated_nets import binary, netconvert_net, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo


def _v_avg(cfg: Path, out: Path, attack: str, *extra: str, targets: str, end: int = 250) -> tuple[float, int]:
    """(the targets' during-window V_avg, the number of collisions) of one run."""
    code = main(["run", "--sumocfg", str(cfg), "--attack", attack, *extra, "--targets", targets, "--window", f"0:{end}",
                 "--seed", "7", "--out", str(out)])
    assert code == 0
    with open(out / "metrics.csv", newline="") as f:
        v_avg = next(float(r["v_avg_mps"]) for r in csv.DictReader(f) if r["group"] == "targeted" and r["phase"] == "during")
    with open(out / "collisions.csv", newline="") as f:
        return v_avg, len(list(csv.DictReader(f)))


@pytest.mark.parametrize("model", ["Krauss", "IDM"])
def test_commanded_cars_cross_an_open_rail_crossing_as_plain_sumo(model, tmp_path):
    netconvert_net(tmp_path, "n", '<node id="A" x="0" y="0"/><node id="X" x="400" y="0" type="rail_crossing"/>'
                   '<node id="C" x="800" y="0"/><node id="N" x="400" y="600"/><node id="S" x="400" y="-600"/>',
                   '<edge id="AX" from="A" to="X" numLanes="1" speed="13.89"/><edge id="XC" from="X" to="C" numLanes="1" speed="13.89"/>'
                   '<edge id="NX" from="N" to="X" numLanes="1" speed="30" allow="rail"/>'
                   '<edge id="XS" from="X" to="S" numLanes="1" speed="30" allow="rail"/>')
    (tmp_path / "r.rou.xml").write_text(
        f'<routes><vType id="car" carFollowModel="{model}" sigma="0" speedDev="0"/>'
        '<vType id="train" vClass="rail" length="100" sigma="0" speedDev="0" maxSpeed="30"/>'
        '<flow id="v" type="car" begin="0" end="200" period="5" departSpeed="max" from="AX" to="XC"/>'
        '<flow id="t" type="train" begin="10" end="200" period="45" departSpeed="max" from="NX" to="XS"/></routes>')
    cfg = write_sumocfg(tmp_path, "n.net.xml", "r.rou.xml", 250)
    plain = _v_avg(cfg, tmp_path / "plain", "none", targets="type:car")
    commanded = _v_avg(cfg, tmp_path / "commanded", "truth", "--command-truth", targets="type:car")
    assert plain[1] == 0 and commanded[1] == 0
    assert commanded[0] == pytest.approx(plain[0], rel=0.002)


def test_commanded_cars_drive_an_actuated_grid_as_plain_sumo(tmp_path):
    subprocess.run([binary("netgenerate"), "--grid", "--grid.number", "4", "--grid.length", "150", "--default.lanenumber", "1",
                    "--tls.guess", "true", "--default-junction-type", "traffic_light", "--tls.default-type", "actuated",
                    "-o", "g.net.xml"], cwd=tmp_path, check=True, capture_output=True)
    import sumo

    random_trips = Path(sumo.__file__).parent / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "g.net.xml", "-b", "0", "-e", "300", "-p", "1.2", "--seed", "42",
                    "-o", "trips.xml", "--validate"], cwd=tmp_path, check=True, capture_output=True)
    (tmp_path / "types.add.xml").write_text('<additional><vType id="DEFAULT_VEHTYPE" sigma="0" speedDev="0"/></additional>')
    cfg = write_sumocfg(tmp_path, "g.net.xml", "trips.xml", 400, additional="types.add.xml")
    plain = _v_avg(cfg, tmp_path / "plain", "none", targets="fraction:0.3", end=400)
    commanded = _v_avg(cfg, tmp_path / "commanded", "truth", "--command-truth", targets="fraction:0.3", end=400)
    assert plain[1] == 0 and commanded[1] == 0
    assert commanded[0] == pytest.approx(plain[0], rel=0.002)
