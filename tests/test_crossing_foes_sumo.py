"""A car inside the junction on a lane crossing a taken-over vehicle's way, that SUMO's own model
stops before the junction for harder than the vehicle can brake (sumo/crossing_foes.py).

On a 3x3 two-lane light grid of IDM cars (0.25 s steps, actionStepLength 0.5 s), car 46 going
straight on green at 13.6 m/s meets car 8, which has turned left past its internal junction across
46's way. TraCI's getLeader names no leader; SUMO's safe speed is a stop 1.8 m ahead, at the
junction. Plain SUMO brakes at the emergency deceleration (9 m/s2) and enters the junction; the
commanded truth, with safe speed on, stopped at once (-54 m/s2), and so did car 101 at 112 s.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from generated_nets import binary, sumo_release, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo


def _grid(d: Path) -> Path:
    subprocess.run([binary("netgenerate"), "--grid", "--grid.number", "3", "--grid.length", "200", "--default.lanenumber", "2",
                    "--default-junction-type", "traffic_light", "-o", "g.net.xml"], cwd=d, check=True, capture_output=True)
    import sumo

    random_trips = Path(sumo.__file__).parent / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "g.net.xml", "-b", "0", "-e", "300", "-p", "0.8", "--seed", "42",
                    "-r", "trips.rou.xml", "-o", "trips.xml", "--validate", "--trip-attributes", 'type="dist"'],
                   cwd=d, check=True, capture_output=True)
    (d / "types.add.xml").write_text('<additional><vTypeDistribution id="dist"><vType id="idm" carFollowModel="IDM" '
                                     'speedDev="0" actionStepLength="0.5"/></vTypeDistribution></additional>')
    return write_sumocfg(d, "g.net.xml", "trips.rou.xml", 130, "types.add.xml", step_length_s=0.25)


def _speeds(cfg: Path, out: Path, *attack: str) -> dict[tuple[str, float], float]:
    code = main(["run", "--sumocfg", str(cfg), *attack, "--targets", "fraction:0.3", "--window", "0:120", "--seed", "7",
                 "--out", str(out)])
    assert code == 0
    with open(out / "fcd.csv", newline="") as f:
        return {(r["vehicle_id"], float(r["timestep_time"])): float(r["vehicle_speed"])
                for r in csv.DictReader(f, delimiter=";") if r["vehicle_speed"]}


@pytest.mark.skipif(sumo_release() < (1, 28), reason="measured on SUMO 1.28; on 1.26 the same inputs give other traffic, and "
                    "the rule is off there (sumo/path_leaders.py emergency_speed)")
def test_commanded_truth_brakes_for_a_crossing_foe_as_plain_sumo(tmp_path):
    cfg = _grid(tmp_path)
    plain = _speeds(cfg, tmp_path / "plain", "--attack", "none")
    commanded = _speeds(cfg, tmp_path / "commanded", "--attack", "truth", "--command-truth")
    for car, until_s in (("46", 58.0), ("101", 118.0)):
        samples = sorted(k for k in plain if k[0] == car and 50.0 <= k[1] <= until_s)
        assert len(samples) > 20
        # was: 13.6 m/s to 0 in one step, where plain SUMO braked at 9 m/s2 into the junction
        assert [commanded.get(k) for k in samples] == pytest.approx([plain[k] for k in samples], abs=1e-6)
