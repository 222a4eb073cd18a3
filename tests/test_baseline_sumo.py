"""Reproduction: the 8 baseline runs (4 scenarios x ev/ice) against the paper's baseline table."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest

from sumo_attacks import __version__

from sumo_attacks.core import paper_data as paper
from sumo_attacks.run.scenario import load_scenario
from sumo_attacks.run.outputs import COLLISION_COLUMNS, METRICS_COLUMNS
from sumo_attacks.run.runner import run_scenario

pytestmark = pytest.mark.sumo

RUNS = [(f"paper-{s}", pt) for s in paper.SCENARIOS for pt in paper.POWERTRAINS]
V_AVG_TOLERANCE = 0.02
THW_TOLERANCE = 0.03

# the output contract of issue 2, spelled out (not imported) so a change of the code shows here
METRICS_HEADER = "phase,start_s,end_s,v_avg_mps,vsd_mean_mps,ssd_mean_m,thw_mean_s,valid"
COLLISIONS_HEADER = "time_s,collider,victim,kind"


@pytest.fixture(scope="module")
def baseline_runs(tmp_path_factory) -> dict[tuple[str, str], Path]:
    root = tmp_path_factory.mktemp("baseline")
    outs = {}
    for name, powertrain in RUNS:
        out = root / f"{name}-{powertrain}"
        run_scenario(load_scenario(name, {"fleet.powertrain": powertrain}), out)
        outs[(name, powertrain)] = out
    return outs


def _metrics(out: Path) -> dict[str, dict[str, str]]:
    with (out / "metrics.csv").open(newline="", encoding="utf-8") as fh:
        return {row["phase"]: row for row in csv.DictReader(fh)}


@pytest.mark.parametrize(("name", "powertrain"), RUNS)
def test_pre_phase_matches_paper(baseline_runs, name, powertrain):
    pre = _metrics(baseline_runs[(name, powertrain)])["pre"]
    v_paper = paper.baseline(name, powertrain, "pre", "v_avg_mps")
    thw_paper = paper.baseline(name, powertrain, "pre", "thw_mean_s")
    assert float(pre["v_avg_mps"]) == pytest.approx(v_paper, rel=V_AVG_TOLERANCE)
    assert float(pre["thw_mean_s"]) == pytest.approx(thw_paper, rel=THW_TOLERANCE)


@pytest.mark.parametrize(("name", "powertrain"), RUNS)
def test_output_contract(baseline_runs, name, powertrain):
    out = baseline_runs[(name, powertrain)]
    for filename in ("fcd.csv", "collisions.csv", "metrics.csv", "run.json", "sumo.log"):
        assert (out / filename).is_file(), filename
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")], "temporary files left behind"

    metrics_lines = (out / "metrics.csv").read_text(encoding="utf-8").splitlines()
    assert metrics_lines[0] == METRICS_HEADER == ",".join(METRICS_COLUMNS)
    rows = _metrics(out)
    assert list(rows) == ["pre", "during", "post"]
    assert [(r["start_s"], r["end_s"]) for r in rows.values()] == [
        ("30.000000", "60.000000"), ("60.000000", "90.000000"), ("90.000000", "120.000000"),
    ]
    assert all(r["valid"] == "true" for r in rows.values())

    collisions = (out / "collisions.csv").read_text(encoding="utf-8")
    assert collisions == COLLISIONS_HEADER + "\n" and COLLISIONS_HEADER == ",".join(COLLISION_COLUMNS)
    assert "collision" not in (out / "sumo.log").read_text(encoding="utf-8").lower()

    run = json.loads((out / "run.json").read_text(encoding="utf-8"))
    assert run["first_collision_s"] is None
    assert run["seed"] == 42
    assert re.search(r"\b1\.\d+\.\d+\b", run["sumo_version"]), run["sumo_version"]
    assert run["package_version"] == __version__
    assert run["attacked"] == list(load_scenario(name).attack.targets)
    assert run["config"]["fleet"]["powertrain"] == powertrain
    assert run["config"]["scenario"]["name"] == name
    assert load_scenario(name, {"fleet.powertrain": powertrain}).to_dict() == run["config"]


def test_fcd_has_every_vehicle_every_step(baseline_runs):
    from sumo_attacks.sumo.fcd import iter_fcd

    out = baseline_runs[("paper-IV", "ice")]
    per_time: dict[float, int] = {}
    for s in iter_fcd(out / "fcd.csv"):
        per_time[s.time_s] = per_time.get(s.time_s, 0) + 1
    assert set(per_time.values()) == {10}
    assert len(per_time) == pytest.approx(120.0 / 0.033, abs=2)
