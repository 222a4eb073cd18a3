"""Severity classes (ComFASE/SUFI) on hand-made outcomes, without SUMO."""

import math

import pytest

from sumo_attacks.core import severity
from sumo_attacks.core.severity import SeverityThresholds, classify


@pytest.mark.parametrize("decel, collided, deviated, expected", [
    (9.0, False, False, "non-effective"),  # nothing changed: braking is the attack-free run's
    (0.0, False, True, "negligible"),
    (1.5, False, True, "negligible"),  # the threshold itself is still negligible
    (1.51, False, True, "benign"),
    (5.0, False, True, "benign"),
    (5.01, False, True, "severe"),
    (0.0, True, True, "collision"),
    (0.0, True, False, "collision"),
    (math.nan, False, True, "negligible"),
])
def test_classes(decel, collided, deviated, expected):
    assert classify(decel, collided, deviated) == expected


def test_thresholds_are_parameters():
    strict = SeverityThresholds(negligible_decel_mps2=0.5, benign_decel_mps2=1.0)
    assert classify(0.8, False, True, strict) == "benign"
    assert classify(1.2, False, True, strict) == "severe"
    assert classify(1.2, False, True) == "negligible"


def test_ranks_increase():
    assert [severity.rank(c) for c in severity.CLASSES] == [0, 1, 2, 3, 4]


def test_sweep_results_carry_the_severity_column(tmp_path):
    import json

    from sumo_attacks.campaigns.results import row_from_run_dir

    (tmp_path / "run.json").write_text(json.dumps({
        "status": "ok", "first_collision_s": None, "collisions": 0,
        "controllers": [{"kind": "detection"}, {"kind": "severity", "severity": "benign", "peak_decel_mps2": 3.5}]}))
    row = row_from_run_dir(tmp_path)
    assert row["severity"] == "benign" and row["peak_decel_mps2"] == 3.5
