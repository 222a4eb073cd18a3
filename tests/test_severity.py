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


def _observer_after(received):
    """A SeverityObserver after one command: the truth is a car at 10 m/s, 20 m behind a leader at 8 m/s."""
    from sumo_attacks.core.perception import Perception, VehicleState
    from sumo_attacks.run.severity import SeverityObserver

    truth = Perception(5.0, (VehicleState("a", 10.0, 20.0, 5.0), VehicleState("b", 8.0, math.inf, 5.0)))
    observer = SeverityObserver(fcd_file=None, collisions_file=None, onset_s=None)
    observer.observe(truth, received, -1.5)
    return observer


@pytest.mark.parametrize("received, deviated", [
    ((10.0, 20.0, -2.0), False),  # the truth (v, s, dv)
    ((10.0, 20.0 + 1e-12, -2.0 - 1e-12), False),  # within the tolerance
    ((10.0, 20.0, -1.5), True),  # the relative speed alone corrupted
    ((10.0, 20.001, -2.0), True),  # the gap alone
    ((10.1, 20.0, -2.0), True),  # the own speed alone
    ((10.0, math.inf, -2.0), True),  # the leader hidden
    ((10.0, math.nan, -2.0), True),  # not a number is not the truth
])
def test_a_run_deviates_when_any_received_value_is_not_the_truth(received, deviated):
    from sumo_attacks.core.perception import Perceived

    observer = _observer_after(Perceived(*received))
    assert observer.deviated is deviated
    assert observer._commanded_decel == 1.5


def test_a_forced_speed_is_a_deviation_even_with_true_inputs():
    from sumo_attacks.core.perception import Perceived

    assert _observer_after(Perceived(10.0, 20.0, -2.0, forced_speed_mps=12.0)).deviated
