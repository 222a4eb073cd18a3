"""Detection and mitigation in real SUMO runs on the ring."""

from __future__ import annotations

import csv
from pathlib import Path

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
    # the window is cut to 60-80 s, after the golden BA I EV collision: the same collision, to the ms
    golden = (Path(__file__).parent / "golden" / "ring" / "plain" / "ba_I_ev" / "collisions.csv").read_text().splitlines()[1]
    assert result.first_collision_s == pytest.approx(float(golden.split(",")[0]), abs=5e-4)
    row = summary(tmp_path)["consistency"]
    assert row["detected"] == "1" and row["false_positives"] == "0"
    assert 60.0 <= float(row["detection_s"]) < result.first_collision_s
    assert float(row["lead_s"]) == pytest.approx(result.first_collision_s - float(row["detection_s"]), abs=1e-5)


def test_dpda_on_a_ring_in_equilibrium_is_not_detectable(tmp_path):
    """Scenario I is in equilibrium: DPDA's delayed data are the current ones to well inside the
    sensor noise, so the run is flagged, not counted as a miss."""
    scenario = load_scenario("paper-I", {"attack.name": "dpda"})
    run_scenario(scenario, tmp_path, extra_controllers=[detection_observer(scenario)])
    with open(tmp_path / "detection.csv", newline="") as fh:
        v1 = next(r for r in csv.DictReader(fh) if r["detector"] == "consistency" and r["vehicle_id"] == "1")
    assert v1["detectable"] == "false" and float(v1["deviation_sigmas"]) < 1.0
    assert float(v1["max_leader_speed_dev_mps"]) < 0.3 and float(v1["max_gap_dev_m"]) < 0.5
    for r in summary(tmp_path).values():
        assert (r["attacked"], r["not_detectable"], r["detectable"], r["tpr"]) == ("1", "1", "0", "")


def test_warning_is_tied_to_the_vehicle_that_collides(tmp_path):
    """PA in Scenario IV: vehicle 6 runs into 5 first; the warning is 6's own alarm before that."""
    scenario = load_scenario("paper-IV", {"attack.name": "pa"})
    result = run_scenario(scenario, tmp_path, extra_controllers=[detection_observer(scenario)])
    first = result.collisions[0]
    assert (first.collider, first.victim) == ("6", "5")
    row = summary(tmp_path)["consistency"]
    assert row["collider"] == "6" and row["collider_attacked"] == "true"
    with open(tmp_path / "detection.csv", newline="") as fh:
        v6 = next(r for r in csv.DictReader(fh) if r["detector"] == "consistency" and r["vehicle_id"] == "6")
    assert float(row["collider_alarm_s"]) == pytest.approx(float(v6["detection_s"]), abs=1e-6)
    assert float(row["warning_s"]) == pytest.approx(first.time_s - float(v6["detection_s"]), abs=1e-5)
    assert float(row["warning_s"]) < float(row["lead_s"])  # another vehicle was alarmed earlier


def test_mitigation_prevents_the_blinding_collision(tmp_path):
    scenario = load_scenario("paper-I", {**SHORT, "attack.name": "ba"})
    unmitigated = run_scenario(scenario, tmp_path / "off", extra_controllers=[detection_observer(scenario)])
    mitigated = run_scenario(scenario, tmp_path / "on", extra_controllers=[mitigation_for(scenario)])
    assert unmitigated.collisions and not mitigated.collisions
    with open(tmp_path / "on" / MITIGATION_FILE, newline="") as fh:
        fallback = {r["vehicle_id"]: r for r in csv.DictReader(fh)}
    # BA in Scenario I: vehicle 1 falls back from the consistency alarm (60.093 s, 3 samples
    # after the onset) to the hand-back at the first step past the window (80.025 s)
    assert set(fallback) == {"1"} and fallback["1"]["fallbacks"] == "1"
    assert float(fallback["1"]["first_fallback_s"]) == pytest.approx(60.093, abs=1e-6)
    assert float(fallback["1"]["fallback_time_s"]) == pytest.approx(80.025 - 60.093, abs=1e-6)
    assert float(fallback["1"]["attacked_time_s"]) == pytest.approx(80.025 - 60.027, abs=1e-6)
    # the fallback keeps a larger time gap: the attacked vehicle ends slower than unattacked traffic
    base = run_scenario(load_scenario("paper-I", SHORT), tmp_path / "base")
    during = lambda r: next(m for m in r.metrics if m.phase == "during").v_avg_mps
    assert during(mitigated) < during(base)


def test_fallback_time_never_exceeds_the_time_under_attack(tmp_path):
    """DPDA 6 s in Scenario IV (the issue's example): vehicle 5's alarm rises at 79.695 s, 10.3 s
    before its window closes at 90 s; its fallback ends at the hand-back, not with the run."""
    scenario = load_scenario("paper-IV", {"attack.name": "dpda"})
    run_scenario(scenario, tmp_path, extra_controllers=[mitigation_for(scenario)])
    with open(tmp_path / MITIGATION_FILE, newline="") as fh:
        rows = {r["vehicle_id"]: r for r in csv.DictReader(fh)}
    assert set(rows) == {"1", "5", "6"}
    handed_back_s, taken_over_s = 90.024, 60.027  # the steps (0.033 s) around the window [60, 90)
    for r in rows.values():
        assert float(r["attacked_time_s"]) == pytest.approx(handed_back_s - taken_over_s, abs=1e-6)
        assert float(r["fallback_time_s"]) <= float(r["attacked_time_s"])
    assert float(rows["5"]["first_fallback_s"]) == pytest.approx(79.695, abs=1e-6)
    assert float(rows["5"]["fallback_time_s"]) == pytest.approx(handed_back_s - 79.695, abs=1e-6)
    assert rows["1"]["fallbacks"] == "2" and float(rows["1"]["fallback_time_s"]) == pytest.approx(24.684, abs=1e-6)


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
