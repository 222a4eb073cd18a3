"""`--attack truth` stays plain SUMO where vTypes ignore foes at random (jmIgnoreFoeProb).

getNextLinks asks whether each link is open for the vehicle, and with jmIgnoreFoeProb that check
draws from SUMO's random streams: asking it for the targets in the steps SUMO drove itself (the
junction state the own model keeps) changed plain SUMO's trajectories (3x3 priority grid, half the
vehicles targeted: the summed FCD speeds 123,588 against plain SUMO's 125,359). The own model reads
the first link from the lane's links instead (sumo/own_model.py `_first_link`), which draw nothing.
"""

from __future__ import annotations


import pytest

from generated_nets import one_lane_grid
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo


def test_truth_is_plain_sumo_with_foes_ignored_at_random(tmp_path):
    cfg = one_lane_grid(tmp_path, "priority", 'sigma="0" speedDev="0" jmIgnoreFoeProb="0.2" jmIgnoreFoeSpeed="5"')
    fcd = {}
    for attack in ("none", "truth"):
        out = tmp_path / attack
        assert main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:0.5", "--window", "0:200",
                     "--seed", "7", "--out", str(out)]) == 0
        fcd[attack] = (out / "fcd.csv").read_bytes()
    assert fcd["truth"].count(b"\n") > 5000
    assert fcd["truth"] == fcd["none"]
