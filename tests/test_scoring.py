"""Detection scoring on hand-made alarm episodes (no SUMO): every number of detection.csv and
detection_summary.csv pinned, so a changed definition fails here."""

from __future__ import annotations

import math

import pytest

from sumo_attacks.core.scoring import (
    DETECTABLE_NOISE_SIGMAS, Deviation, Episode, aggregate, input_deviation, score_run, score_vehicle,
)
from sumo_attacks.detectors.sensor import OnboardSensor

ONSET, END, RUN_END = 60.0, 90.0, 120.0
SIGMAS = (OnboardSensor().gap_noise_m, OnboardSensor().speed_noise_mps, OnboardSensor().own_speed_noise_mps)


def vehicle(vid, episodes, attacked=True, detectable=True, collision_s=None, first_collision_s=None, onset=ONSET):
    return score_vehicle(vid, [Episode(*e) for e in episodes], attacked=attacked, detectable=detectable,
                         onset_s=onset, end_s=END, run_end_s=RUN_END, first_collision_s=first_collision_s,
                         collision_s=collision_s)


# --------------------------------------------------------------------------- one vehicle


def test_target_detected_by_the_first_alarm_rising_inside_its_window():
    # one alarm before the onset (still on at 61), a new one at 63.2, one after the window
    v = vehicle("1", [(55.0, 61.0, "gap"), (63.2, 70.0, "speed"), (95.0, None, "gap")])
    assert v.detection_s == 63.2 and v.latency_s == pytest.approx(3.2) and v.reason == "speed"
    assert v.first_alarm_s == 55.0 and v.alarms == 3 and v.pre_onset_alarms == 1
    assert v.alarm_time_s == pytest.approx(6.0 + 6.8 + 25.0)  # the open alarm ends with the run
    assert not v.false_positive  # alarms on a target are never false positives


def test_alarm_at_the_onset_counts_one_at_the_window_end_does_not():
    assert vehicle("1", [(60.0, 61.0)]).latency_s == 0.0
    late = vehicle("1", [(90.0, 91.0)])
    assert math.isnan(late.detection_s) and math.isnan(late.latency_s) and late.pre_onset_alarms == 0


def test_clean_vehicle_with_one_alarm_before_the_collision_is_a_false_positive():
    one = vehicle("3", [(40.0, 41.0)], attacked=False, first_collision_s=70.0)
    assert one.false_positive and one.alarms == 1 and math.isnan(one.detection_s) and one.pre_onset_alarms == 0
    after_crash = vehicle("3", [(70.0, 71.0)], attacked=False, first_collision_s=70.0)
    assert not after_crash.false_positive
    no_crash = vehicle("3", [(119.0, None)], attacked=False)
    assert no_crash.false_positive
    assert not vehicle("3", [], attacked=False).false_positive


def test_not_detectable_target_is_never_detectable_and_a_clean_vehicle_neither():
    assert not vehicle("1", [(61.0, 62.0)], detectable=False).detectable
    assert not vehicle("3", [], attacked=False, detectable=True).detectable


def test_warning_is_the_colliders_own_alarm_before_its_collision():
    v = vehicle("6", [(50.0, 55.0), (61.0, 62.0), (66.0, 80.0)], collision_s=68.4, first_collision_s=68.4)
    assert v.collision_s == 68.4 and v.warning_s == pytest.approx(68.4 - 61.0)  # the pre-onset alarm does not warn
    silent = vehicle("6", [(69.0, 80.0)], collision_s=68.4, first_collision_s=68.4)
    assert math.isnan(silent.warning_s)
    assert math.isnan(vehicle("1", [(61.0, None)]).warning_s)  # it caused no collision


# --------------------------------------------------------------------------- one run

def run_a():
    """Targets 1 (fast), 5 (slow), 6 (missed), 9 (not detectable, alarmed by chance);
    clean 3 (one false alarm), 7 (alarm only after the crash). Vehicle 5 causes the first collision."""
    return [
        vehicle("1", [(55.0, 58.0), (60.027, 70.0)]),
        vehicle("5", [(79.695, 85.0)], collision_s=82.0, first_collision_s=82.0),
        vehicle("6", []),
        vehicle("9", [(75.0, 76.0)], detectable=False),
        vehicle("3", [(65.0, 66.0)], attacked=False, first_collision_s=82.0),
        vehicle("7", [(83.0, 90.0)], attacked=False, first_collision_s=82.0),
    ]


def test_run_score_counts_and_rates():
    r = score_run(run_a(), first_collision_s=82.0, collider="5")
    assert (r.attacked, r.not_detectable, r.detectable, r.detected, r.not_detectable_detected) == (4, 1, 3, 2, 1)
    assert r.tpr == pytest.approx(2 / 3)  # over the detectable targets, not every watched vehicle (6) nor every target (4)
    assert r.pre_onset_alarms == 1
    assert (r.negatives, r.false_positives, r.fpr) == (2, 1, 0.5)


def test_run_latency_first_median_max_over_detected_vehicles():
    r = score_run(run_a(), first_collision_s=82.0, collider="5")
    assert r.detection_s == 60.027 and r.latency_s == pytest.approx(0.027)
    assert r.median_latency_s == pytest.approx((0.027 + 19.695) / 2) and r.max_latency_s == pytest.approx(19.695)
    three = score_run([vehicle("1", [(61.0, None)]), vehicle("5", [(62.0, None)]), vehicle("6", [(70.0, None)])])
    assert (three.latency_s, three.median_latency_s, three.max_latency_s) == (1.0, 2.0, 10.0)


def test_run_warning_tied_to_the_collider_not_to_the_first_detection():
    r = score_run(run_a(), first_collision_s=82.0, collider="5")
    assert r.lead_s == pytest.approx(82.0 - 60.027)  # first detection of any vehicle
    assert r.collider == "5" and r.collider_attacked
    assert r.collider_alarm_s == pytest.approx(79.695) and r.warning_s == pytest.approx(82.0 - 79.695)
    unwatched = score_run(run_a(), first_collision_s=82.0, collider="10")  # an HDV: no V2V, not watched
    assert not unwatched.collider_attacked and math.isnan(unwatched.collider_alarm_s) and math.isnan(unwatched.warning_s)


def test_run_without_detectable_target_has_no_tpr():
    r = score_run([vehicle("1", [], detectable=False), vehicle("3", [], attacked=False)])
    assert (r.attacked, r.not_detectable, r.detectable, r.detected) == (1, 1, 0, 0)
    assert math.isnan(r.tpr) and r.fpr == 0.0 and math.isnan(r.latency_s) and math.isnan(r.max_latency_s)


def test_baseline_run_has_only_negatives():
    r = score_run([vehicle(v, [], attacked=False, onset=None) for v in ("1", "3", "5")])
    assert (r.attacked, r.negatives, r.false_positives, r.fpr) == (0, 3, 0, 0.0) and math.isnan(r.tpr)


# --------------------------------------------------------------------------- deviation


def test_deviation_beyond_the_noise():
    # DPDA in Scenario I: the delayed data are the current ones to 0.16 m and 0.05 m/s (0.31 sigma)
    assert not Deviation(0.155, 0.046, 0.0).detectable(*SIGMAS)
    assert Deviation(0.155, 0.046, 0.0).sigmas(*SIGMAS) == pytest.approx(0.31)
    assert DETECTABLE_NOISE_SIGMAS == 1.0
    assert Deviation(0.51, 0.0, 0.0).detectable(*SIGMAS) and not Deviation(0.5, 0.0, 0.0).detectable(*SIGMAS)
    assert Deviation(0.0, 0.31, 0.0).detectable(*SIGMAS) and Deviation(0.0, 0.0, 0.051).detectable(*SIGMAS)
    assert Deviation(forced=True).detectable(*SIGMAS)  # the actuator itself commanded


def test_input_deviation_per_input():
    assert input_deviation(20.0, 12.0, 10.0, 18.5, 12.5, 9.9) == pytest.approx((1.5, 0.5, 0.1))
    assert input_deviation(math.inf, 10.0, 10.0, math.inf, 10.0, 10.0) == (0.0, 0.0, 0.0)
    assert input_deviation(20.0, 10.0, 10.0, math.inf, 10.0, 10.0)[0] == math.inf


# --------------------------------------------------------------------------- many runs


def summary_row(**kw):
    base = {"attacked": 1, "not_detectable": 0, "detectable": 1, "detected": 1, "tpr": 1.0, "pre_onset_alarms": 0,
            "negatives": 4, "false_positives": 0, "fpr": 0.0, "latency_s": 1.0, "first_collision_s": "", "lead_s": "",
            "warning_s": ""}
    return {**base, **kw}


def test_aggregate_per_run_and_per_vehicle_differ_and_both_are_given():
    # like DPDA over the four scenarios: I and III not detectable, II all 3 targets detected, IV 1 of 5
    runs = [
        summary_row(attacked=1, not_detectable=1, detectable=0, detected=0, tpr=""),  # I
        summary_row(attacked=3, detectable=3, detected=3, tpr=1.0),  # II
        summary_row(attacked=3, not_detectable=3, detectable=0, detected=0, tpr=""),  # III
        summary_row(attacked=5, detectable=5, detected=1, tpr=0.2, false_positives=1, fpr=0.25),  # IV
    ]
    a = aggregate(runs)
    assert a["tpr_per_run"] == pytest.approx((1.0 + 0.2) / 2) and a["tpr_runs"] == 2
    assert a["tpr_per_vehicle"] == pytest.approx(4 / 8)
    assert (a["positives"], a["not_detectable"], a["not_detectable_runs"], a["detectable"], a["detected"]) == (12, 4, 2, 8, 4)
    assert a["fpr_attacked_per_vehicle"] == pytest.approx(1 / 16) and a["fpr_attacked_per_run"] == pytest.approx(0.25 / 4)
    assert math.isnan(a["fpr_baseline_per_vehicle"]) and a["baseline_runs"] == 0


def test_aggregate_false_positives_of_baseline_and_attacked_runs_apart():
    runs = [summary_row(attacked=0, detectable=0, detected=0, tpr="", negatives=5, false_positives=1, fpr=0.2),
            summary_row(attacked=0, detectable=0, detected=0, tpr="", negatives=5, false_positives=0, fpr=0.0),
            summary_row(attacked=3, detectable=3, detected=3, negatives=2, false_positives=2, fpr=1.0)]
    a = aggregate(runs)
    assert (a["baseline_runs"], a["false_positives_baseline"], a["negatives_baseline"]) == (2, 1, 10)
    assert a["fpr_baseline_per_vehicle"] == pytest.approx(0.1) and a["fpr_baseline_per_run"] == pytest.approx(0.1)
    assert a["fpr_attacked_per_vehicle"] == 1.0 and a["false_positives_attacked"] == 2


def test_aggregate_latency_per_vehicle_and_warning_of_colliders():
    runs = [summary_row(latency_s=0.5, first_collision_s=70.0, lead_s=9.0, warning_s=2.0),
            summary_row(latency_s=3.0, first_collision_s=80.0, lead_s=5.0, warning_s=""),
            summary_row(latency_s=1.0)]
    vehicles = [{"detectable": "true", "latency_s": x} for x in ("0.5", "1.0", "19.7", "3.0", "")] + \
               [{"detectable": "false", "latency_s": "0.1"}]
    a = aggregate(runs, vehicles)
    assert a["median_latency_s"] == pytest.approx((1.0 + 3.0) / 2) and a["max_latency_s"] == pytest.approx(19.7)
    assert a["median_first_latency_s"] == 1.0
    assert (a["collided_runs"], a["detected_before_collision"], a["collider_warned"]) == (2, 2, 1)
    assert a["median_warning_s"] == 2.0 and a["min_warning_s"] == 2.0
