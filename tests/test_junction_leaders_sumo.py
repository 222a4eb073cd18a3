"""A junction foe is not the leader a taken-over vehicle follows (sumo/path_leaders.py).

TraCI's getLeader also names a vehicle inside the junction ahead on a lane the vehicle's way does
not take; SUMO's own model drives up to the crossing point instead of following it. Fed that foe
as its leader, the commanded truth on a 3x3 all-way-stop grid (one lane, left turns) braked up to
its emergency deceleration where plain SUMO did not brake (35 FCD samples beyond decel, 12
emergency brakings) and drove the targets 3.7 % faster than plain SUMO (its queues dissolved
differently). With the leader on the vehicle's own way, and the foe left to SUMO's safe speed,
it is plain SUMO's to 1e-6 m/s.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from generated_nets import one_lane_grid
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo


def _run(cfg: Path, out: Path, *attack: str, window: str = "0:200") -> tuple[float, int, int]:
    """(the targets' during-window V_avg, collisions, FCD samples of a target braking harder than its decel)."""
    code = main(["run", "--sumocfg", str(cfg), *attack, "--targets", "fraction:0.5", "--window", window, "--seed", "7",
                 "--out", str(out)])
    assert code == 0
    with open(out / "metrics.csv", newline="") as f:
        v_avg = next(float(r["v_avg_mps"]) for r in csv.DictReader(f) if r["group"] == "targeted" and r["phase"] == "during")
    with open(out / "collisions.csv", newline="") as f:
        collisions = len(list(csv.DictReader(f)))
    targeted = set(json.loads((out / "run.json").read_text())["targeted"])
    assert len(targeted) > 50
    with open(out / "fcd.csv", newline="") as f:
        hard = sum(1 for r in csv.DictReader(f, delimiter=";")
                   if r["vehicle_id"] in targeted and float(r["vehicle_acceleration"]) < -4.5 - 0.01)  # SUMO's default decel
    return v_avg, collisions, hard


def test_commanded_truth_does_not_follow_junction_foes(tmp_path):
    cfg = one_lane_grid(tmp_path, "allway_stop", 'sigma="0" speedDev="0"')
    plain = _run(cfg, tmp_path / "plain", "--attack", "none")
    commanded = _run(cfg, tmp_path / "commanded", "--attack", "truth", "--command-truth")
    assert plain[1:] == (0, 0)
    assert commanded[1:] == (0, 0)  # was 35 samples braking beyond decel
    assert commanded[0] == pytest.approx(plain[0], rel=1e-4)  # was +3.7 %


def test_commanded_truth_does_not_follow_a_leader_beyond_its_red_light(tmp_path):
    """SUMO's model stops looking ahead at a closed link: a vehicle past the stop line of the red light
    a car stops at is not its leader (sumo/path_leaders.py). On this actuated grid a car commanded with
    the truth braked for one (it had made a U-turn through the short junction) at 5.28 m/s2, beyond
    its decel; plain SUMO braked at 4.5 for the stop line."""
    cfg = one_lane_grid(tmp_path, "traffic_light", 'sigma="0" speedDev="0"', "--tls.default-type", "actuated")
    plain = _run(cfg, tmp_path / "plain", "--attack", "none")
    commanded = _run(cfg, tmp_path / "commanded", "--attack", "truth", "--command-truth")
    assert plain[1:] == (0, 0)
    assert commanded[1:] == (0, 0)  # was 1 sample braking beyond decel
    assert commanded[0] == pytest.approx(plain[0], rel=1e-4)


def test_commanded_truth_does_not_follow_a_leader_past_the_internal_junction_it_waits_at(tmp_path):
    """SUMO's model stops looking ahead at a closed link out of an internal lane too (an internal
    junction it waits at): a car on the U-turn of this delay-based grid, waiting for a car merging
    into its next lane, was given the car beyond the internal junction (inside its minGap) and
    stopped at once (-6.51 m/s2) where plain SUMO braked at its decel to the internal stop point."""
    cfg = one_lane_grid(tmp_path, "traffic_light", 'sigma="0" speedDev="0"', "--tls.default-type", "delay_based")
    plain = _run(cfg, tmp_path / "plain", "--attack", "none")
    commanded = _run(cfg, tmp_path / "commanded", "--attack", "truth", "--command-truth")
    assert plain[1] == commanded[1] == 0
    assert commanded[2] <= plain[2]  # braking beyond decel only where plain SUMO brakes so too
    assert commanded[0] == pytest.approx(plain[0], rel=1e-4)


def test_commanded_truth_does_not_follow_a_leader_past_the_minor_link_it_waits_at(tmp_path):
    """At a priority junction too: SUMO's model waits at a closed minor link without following the
    vehicle beyond it. A car about to make a U-turn through a minor link, with a car standing in the
    junction across its way, was given the car that had made the U-turn before it and braked at 5.25
    m/s2 (decel 4.5); plain SUMO braked at 4.34 for the link."""
    cfg = one_lane_grid(tmp_path, "priority", 'sigma="0" speedDev="0"', period_s=0.8, trips_end_s=250, end_s=100)
    plain = _run(cfg, tmp_path / "plain", "--attack", "none", window="0:100")
    commanded = _run(cfg, tmp_path / "commanded", "--attack", "truth", "--command-truth", window="0:100")
    assert plain[1:] == (0, 0)
    assert commanded[1:] == (0, 0)  # was 1 sample braking beyond decel
    assert commanded[0] == pytest.approx(plain[0], rel=1e-4)
