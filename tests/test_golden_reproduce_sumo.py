"""A reduced reproduction, through the public `reproduce`, gives byte for byte the golden files.

The goldens in tests/golden/ring/ were made from the code before the layout by layer; every run
of DPDA (6 s) and BA in Scenarios I and IV, both powertrains, with its mitigated twin where it
collided, must write the same metrics.csv, collisions.csv and detection_summary.csv (and the
twins' metrics.csv and collisions.csv); severity.csv and energy.csv are those of the code before
the live FCD (issue 12), which read them from SUMO's FCD file. tools/check_golden.py does the same for every run.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_attacks.campaigns.experiments import paper_experiments, select
from sumo_attacks.campaigns.reproduce import reproduce

GOLDEN = Path(__file__).parent / "golden" / "ring"
RUN_FILES = ("metrics.csv", "collisions.csv", "detection_summary.csv", "severity.csv", "energy.csv")
TWIN_FILES = ("metrics.csv", "collisions.csv")


def _differences(produced: Path, golden: Path, names) -> list[str]:
    out = []
    for name in names:
        want, got = golden / name, produced / name
        if not want.is_file():
            continue
        if not got.is_file():
            out.append(f"{got}: missing")
        elif got.read_bytes() != want.read_bytes():
            out.append(f"{got}: differs from {want}")
    return out


@pytest.mark.sumo
def test_reduced_reproduction_is_byte_identical_to_the_goldens(tmp_path):
    experiments = select(paper_experiments(), ["dpda-6s", "ba"], ["I", "IV"])
    assert len(experiments) == 8
    result = reproduce(tmp_path, workers=2, experiments=experiments, figures=False, progress=False)
    assert not result.failed and not [r for r in result.mitigated if r.error]
    twins = sorted(p.name for p in (GOLDEN / "mitigated").iterdir() if p.name in {e.id for e in experiments})
    assert sorted(r.id for r in result.mitigated) == twins
    diffs = []
    for e in experiments:
        diffs += _differences(tmp_path / "runs" / e.id, GOLDEN / "reproduce" / e.id, RUN_FILES)
    for rid in twins:
        diffs += _differences(tmp_path / "mitigated" / rid, GOLDEN / "mitigated" / rid, TWIN_FILES)
    assert not diffs, "\n".join(diffs)
