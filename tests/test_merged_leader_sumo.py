"""A leader that merged into the vehicle's next lane from another approach, its back still in the
junction, is a junction leader, not a lane leader (sumo/path_leaders.py `_merged_from_foe_lane`).

On the spider of tests/generated_nets.py with rerouting (period 10 s, A*, SUMO's routes then take
the turnarounds): vehicle 59, targeted, approaches a U-turn while vehicle 14, which turned left
into the same lane, still has its back on its own junction lane. getLeader names 14 at 21.4 m;
SUMO's own model does not follow it at that gap (plain SUMO drives 13.40 m/s where the follow
speed there is 12.18). Before the rule `truth --command-truth` braked for it 0.5 s early: its
first departure from plain SUMO's trajectories (by more than 0.01 m/s) was 59 at 34 s, and the run
had 8 collisions at the unregulated centre against plain SUMO's 6. Now the first departure comes
at 48 s, inside a collision at the centre, and the collisions are plain SUMO's 6.
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from generated_nets import spider
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo

REROUTING = ("--device.rerouting.probability", "1", "--device.rerouting.period", "10", "--routing-algorithm", "astar",
             "--device.rerouting.adaptation-steps", "5")


def _speeds(out: Path) -> dict[tuple[float, str], float]:
    with open(out / "fcd.csv", newline="") as f:
        return {(float(r["timestep_time"]), r["vehicle_id"]): float(r["vehicle_speed"])
                for r in csv.DictReader(f, delimiter=";") if r["vehicle_id"]}


def test_a_merged_leader_is_left_to_sumos_junction_rules(tmp_path):
    cfg = spider(tmp_path)
    runs = {}
    for attack, extra in (("none", ()), ("truth", ("--command-truth",))):
        out = tmp_path / attack
        code = main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:0.3", "--window", "5:140",
                     "--seed", "7", *extra, "--out", str(out), "--", *REROUTING])
        assert code == 0, f"{attack}: exit code {code}"
        runs[attack] = _speeds(out)
    plain, commanded = runs["none"], runs["truth"]
    departed = sorted(k for k, v in commanded.items() if k in plain and abs(plain[k] - v) > 0.01)
    assert departed, "the commanded run is expected to depart from plain SUMO somewhere"
    assert departed[0][0] >= 40.0, departed[:3]
