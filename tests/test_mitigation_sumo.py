"""Detection and mitigation in real SUMO runs on the ring."""

from __future__ import annotations

import csv

import pytest

from sumo_attacks.run.scenario import load_scenario
from sumo_attacks.run.detection import SUMMARY_FILE, detection_observer
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run.mitigation import MITIGATION_FILE, Mitigation, mitigation_for
from sumo_attacks.run.runner import run_scenario

pytestmark = pytest.mark.sumo

SHORT = {"simulation.duration_s": 90.0, "phases.pre": [30.0, 60.0], "phases.during": [60.0, 80.0], "phases.post": [80.0, 90.0], "attack.window_s": [60.0, 80.0]}


def summary(out) -> dict[str, dict]:
    with open(out / SUMMARY_FILE, newline="") as fh:
        return {r["detector"]: r for r in csv.DictReader(fh)}


def test_baseline_detectors_quiet_on_every_acc_vehicle(tmp_path):
    scenario = load_scenario("paper-IV", SHORT)
    run_scenario(scenario, tmp_path, extra_controllers=[detection_observer(scenario)])
    rows = summary(tmp_path)
    assert set(rows) == {"consistency", "plausibility", "residual"}
    for r in rows.values():
        assert r["negatives"] == "5" and r["false_positives"] == "0" and r["attacked"] == "0"


def test_blinding_detected_before_the_collision(tmp_path):
    scenario = load_scenario("paper-I", {**SHORT, "attack.name": "ba"})
    result = run_scenario(scenario, tmp_path, extra_controllers=[detection_observer(scenario)])
    assert result.first_collision_s is not None
    row = summary(tmp_path)["consistency"]
    assert row["detected"] == "1" and row["false_positives"] == "0"
    assert 60.0 <= float(row["detection_s"]) < result.first_collision_s
    assert float(row["lead_s"]) == pytest.approx(result.first_collision_s - float(row["detection_s"]), abs=1e-5)


def test_mitigation_prevents_the_blinding_collision(tmp_path):
    scenario = load_scenario("paper-I", {**SHORT, "attack.name": "ba"})
    unmitigated = run_scenario(scenario, tmp_path / "off", extra_controllers=[detection_observer(scenario)])
    mitigated = run_scenario(scenario, tmp_path / "on", extra_controllers=[mitigation_for(scenario)])
    assert unmitigated.collisions and not mitigated.collisions
    with open(tmp_path / "on" / MITIGATION_FILE, newline="") as fh:
        fallback = {r["vehicle_id"]: r for r in csv.DictReader(fh)}
    assert set(fallback) == {"1"} and float(fallback["1"]["fallback_time_s"]) > 10.0
    # the fallback keeps a larger time gap: the attacked vehicle ends slower than unattacked traffic
    base = run_scenario(load_scenario("paper-I", SHORT), tmp_path / "base")
    during = lambda r: next(m for m in r.metrics if m.phase == "during").v_avg_mps
    assert during(mitigated) < during(base)


def test_mitigation_off_keeps_the_trajectories(tmp_path):
    """The observer alone (no policy) does not change the motion."""
    scenario = load_scenario("paper-I", {**SHORT, "attack.name": "ba"})
    plain = run_scenario(scenario, tmp_path / "plain")
    observed = run_scenario(scenario, tmp_path / "observed", extra_controllers=[detection_observer(scenario)])
    assert plain.metrics == observed.metrics and plain.collisions == observed.collisions


def test_mitigation_rejects_unknown_detector():
    scenario = load_scenario("paper-I", SHORT)
    with pytest.raises(ConfigError):
        Mitigation(detection_observer(scenario, ["plausibility"]), ("consistency",))
    with pytest.raises(ConfigError):
        mitigation_for(scenario, time_gap_factor=0.5)
