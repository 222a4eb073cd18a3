"""`truth` reproduces plain SUMO on a spider network (priority junctions with minor links, an
unregulated centre): the takeover alone changes neither the targets' speed nor the collisions.

Before the fix the targets drove 6 % slower than plain SUMO there (docs/porting.md, junction
rules): SUMO registers a vehicle that ignores safe speed (speed mode 24) at the links ahead as
one that will not slow down for the lane speeds, so vehicles at minor links waited for it; and a
vehicle inside a junction braked for a turn one lane further on.
"""

from __future__ import annotations

import pytest

from sumo_attacks.cli import main

from generated_nets import spider

V_AVG_TOLERANCE = 0.01  # relative: the task's "within about 1 %"


def _targeted_during(out) -> tuple[float, int]:
    for line in (out / "metrics.csv").read_text().splitlines()[1:]:
        cells = line.split(",")
        if cells[0] == "targeted" and cells[1] == "during":
            return float(cells[4]), int(cells[8])
    raise AssertionError(f"no targeted,during row in {out / 'metrics.csv'}")


@pytest.mark.sumo
def test_truth_matches_plain_sumo_on_a_spider(tmp_path):
    cfg = spider(tmp_path)
    got = {}
    for attack in ("none", "truth"):
        out = tmp_path / attack
        code = main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:0.3", "--window", "5:140",
                     "--seed", "7", "--command-truth", "--out", str(out)])
        assert code == 0, f"{attack}: exit code {code}"
        v_avg, vehicles = _targeted_during(out)
        collisions = len((out / "collisions.csv").read_text().splitlines()) - 1
        got[attack] = (v_avg, vehicles, collisions)
    (plain_v, plain_n, plain_c), (truth_v, truth_n, truth_c) = got["none"], got["truth"]
    assert plain_n == truth_n > 50  # the same targeted vehicles in both runs
    assert abs(truth_v / plain_v - 1.0) <= V_AVG_TOLERANCE, got
    assert truth_c <= plain_c, got  # the takeover adds no collision
