"""A vType whose actionStepLength is longer than the step: SUMO's own model plans only at its action
points and keeps its acceleration in between; a taken-over vehicle does the same (run/controller.py).

One car (actionStepLength 1 s, 0.25 s steps, no randomness) behind a leader that stops 10 s: `truth`
drives plain SUMO's trajectory. Before, the controller re-planned every step: 0.76 m/s apart.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from generated_nets import write_straight_road, write_sumocfg
from sumo_attacks.run.runner import run_settings
from sumo_attacks.sumo.fcd import iter_fcd

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def road(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("asl")
    write_straight_road(d)
    (d / "r.rou.xml").write_text(
        '<routes><vType id="lead" sigma="0" speedDev="0" accel="2.6" decel="4.5" maxSpeed="20"/>'
        '<vType id="car" sigma="0" speedDev="0" accel="2.6" decel="4.5" maxSpeed="33" actionStepLength="1.0"/>'
        '<route id="r" edges="AB"/>'
        '<vehicle id="L" type="lead" route="r" depart="0" departSpeed="max"><stop lane="AB_0" endPos="800" duration="10"/></vehicle>'
        '<vehicle id="c" type="car" route="r" depart="4" departSpeed="max"/></routes>')
    return write_sumocfg(d, "r.net.xml", "r.rou.xml", 80, step_length_s=0.25)


def _speeds(fcd: Path) -> dict[float, float]:
    return {s.time_s: s.speed_mps for s in iter_fcd(fcd) if s.vehicle_id == "c"}


def test_a_taken_over_car_acts_only_at_its_action_points(road, tmp_path):
    common = {"sumocfg": str(road), "targets": "type:car", "window": "0:80"}
    plain = run_settings({**common, "attack": "none"}, tmp_path / "plain")
    # the command path (--command-truth): without it the truth's steps are SUMO's own (test_truthful_steps_sumo.py)
    truth = run_settings({**common, "attack": "truth", "command_truth": True}, tmp_path / "truth")
    assert truth.attacked == ("c",)
    a, b = _speeds(plain.out_dir / "fcd.csv"), _speeds(truth.out_dir / "fcd.csv")
    assert len(a) > 250 and set(a) == set(b)
    assert max(abs(a[t] - b[t]) for t in a) <= 1e-6
    assert min(a.values()) < 0.1 < 19.0 < max(a.values())  # it cruised, queued behind the stop and left
    # run.json counts the commands: one per step the car is in the window (each state of it in the FCD but
    # the last, after which the run ends), none without an attack
    assert truth.summary["commands"] == len(b) - 1
    assert plain.summary["commands"] == 0
