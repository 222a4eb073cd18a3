"""Results must not drift by accident: ring runs against golden outputs made before the redesign.

tests/golden/ring/plain/<run id>/ holds metrics.csv and collisions.csv of every run of the paper's
catalog (sumo_attacks/campaigns/experiments.py) as `sumo-attacks run` wrote them before the run
layer was redesigned (issue 10). A run here goes through the public path (`api.run`, the same
RunConfig and runner as the CLI) and must give the same bytes. Scenario IV carries every family
(its collisions included); I and II add the collision-free and the DPDA cases.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_attacks import api
from sumo_attacks.campaigns.experiments import paper_experiments

pytestmark = pytest.mark.sumo

GOLDEN = Path(__file__).parent / "golden" / "ring" / "plain"
CASES = [e for e in paper_experiments() if e.scenario == "IV" or e.family.key in ("baseline", "dpda-6s", "ba") and e.scenario in ("I", "II")]


def test_every_golden_case_is_in_the_catalog():
    ids = {e.id for e in paper_experiments()}
    assert {p.name for p in GOLDEN.iterdir()} == ids
    assert len(CASES) >= 24


@pytest.mark.parametrize("experiment", CASES, ids=lambda e: e.id)
def test_ring_run_matches_its_golden_outputs(experiment, tmp_path):
    result = api.run(experiment.settings(), tmp_path / "run")
    for name in ("metrics.csv", "collisions.csv"):
        got = (tmp_path / "run" / name).read_bytes()
        want = (GOLDEN / experiment.id / name).read_bytes()
        assert got == want, f"{experiment.id}/{name} differs from its golden file"
    first = (GOLDEN / experiment.id / "collisions.csv").read_text().splitlines()[1:2]
    expected_first = float(first[0].split(",")[0]) if first else None
    assert result.first_collision_s == pytest.approx(expected_first) if expected_first is not None else result.first_collision_s is None
