"""The detection observer and the mitigation's bookkeeping, fed scripted alarms (no SUMO):
what detection.csv, detection_summary.csv and mitigation.csv say about a known alarm history."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from sumo_attacks.core.idm import IdmParams
from sumo_attacks.core.perception import Perceived, Perception, VehicleState
from sumo_attacks.run.detection import DetectionObserver
from sumo_attacks.run.mitigation import Mitigation

IDM = IdmParams(accel_mps2=2.0, decel_mps2=9.0, delta=4.0, min_gap_m=2.0, tau_s=1.6, desired_speed_mps=33.0)
DT = 0.033


@dataclass(frozen=True)
class Scripted:
    """A detector whose alarm on vehicle v is on inside the given (start, end) intervals."""

    on: dict
    name: str = "scripted"

    def monitor(self, vid):
        intervals = self.on.get(vid, ())

        class M:
            reason = ""

            def update(self, obs):
                hit = any(a <= obs.time_s < b for a, b in intervals)
                self.reason = "scripted" if hit else ""
                return hit

        return M()


@dataclass(frozen=True)
class Crash:
    time_s: float
    collider: str
    victim: str = "x"


def truth(vid: str, t: float) -> Perception:
    return Perception(t, (VehicleState(vid, 10.0, 20.0, 5.0), VehicleState("L", 10.0, 30.0, 5.0)))


def times(a: float, b: float):
    k = math.ceil(a / DT - 1e-9)
    while round(k * DT, 3) < b:
        yield round(k * DT, 3)
        k += 1


def observer(on, attacked=("1", "5"), watched=("1", "3", "5")):
    return DetectionObserver(detectors=[Scripted(on)], watched=list(watched), idm_for=lambda v: IDM,
                             attacked=attacked, onset_s=60.0, end_s=90.0)


def feed(obs: DetectionObserver, offset_m: dict, until_s: float = 120.0):
    """Every vehicle every step; attacked ones receive the gap + offset inside the window."""
    for t in times(DT, until_s):
        for vid in ("1", "3", "5"):
            p = truth(vid, t)
            rx = Perceived.truth(p)
            if vid in obs.attacked and 60.0 <= t < 90.0:
                rx = Perceived(rx.speed_mps, rx.gap_m + offset_m.get(vid, 0.0), rx.relative_speed_mps)
            obs.observe(vid, p, rx)
        obs._end_time_s = t


def test_observer_rows_and_summary_from_a_known_alarm_history():
    obs = observer({"1": [(61.0, 70.0)], "5": [(50.0, 52.0), (75.0, 80.0)], "3": [(65.0, 66.0)]})
    feed(obs, {"1": 5.0, "5": 0.2})  # 5 m = 10 sigma of the ranging noise; 0.2 m = 0.4 sigma: not detectable
    rows = {r["vehicle_id"]: r for r in obs.rows([Crash(85.0, "1")])}
    assert rows["1"]["detectable"] and rows["1"]["max_gap_dev_m"] == pytest.approx(5.0) and rows["1"]["deviation_sigmas"] == pytest.approx(10.0)
    assert rows["1"]["detection_s"] == pytest.approx(61.017) and rows["1"]["collision_s"] == 85.0
    assert rows["1"]["warning_s"] == pytest.approx(85.0 - 61.017)
    assert not rows["5"]["detectable"] and rows["5"]["max_gap_dev_m"] == pytest.approx(0.2) and rows["5"]["pre_onset_alarms"] == 1
    assert rows["3"]["false_positive"] and rows["3"]["max_gap_dev_m"] == 0.0
    (s,) = obs.summary(85.0, [Crash(85.0, "1")])
    assert (s["attacked"], s["not_detectable"], s["detectable"], s["detected"], s["not_detectable_detected"]) == (2, 1, 1, 1, 1)
    assert s["tpr"] == 1.0 and (s["negatives"], s["false_positives"], s["fpr"]) == (1, 1, 1.0) and s["pre_onset_alarms"] == 1
    assert s["collider"] == "1" and s["collider_attacked"] and s["warning_s"] == pytest.approx(85.0 - 61.017)
    assert s["collision_after_onset_s"] == 25.0 and s["lead_s"] == pytest.approx(85.0 - 61.017)


def test_mitigation_fallback_ends_when_the_vehicle_is_handed_back():
    """An alarm that stays on after the window (the detector keeps watching on true data) must
    not count as fallback after the hand-back: the issue's vehicle 5, 40.3 s reported for a
    vehicle alarmed 10.3 s before its window closed."""
    obs = observer({"5": [(79.695, 100.0)], "1": [(63.228, 70.0), (72.0, 200.0)]})
    mit = Mitigation(obs, ("scripted",))
    released = False
    for t in times(DT, 120.0):
        if t >= 90.0 and not released:  # the controller's first step outside the window
            for vid in ("1", "5"):
                mit.release(vid, t)
            released = True
        for vid in ("1", "5"):
            p = truth(vid, t)
            if t >= 60.0 and not released:
                mit.policy(vid, p, Perceived.truth(p))
            else:
                obs.observe(vid, p, Perceived.truth(p))
        mit._last_time_s = t
    rows = {r["vehicle_id"]: r for r in mit.rows()}
    assert rows["5"]["first_fallback_s"] == pytest.approx(79.695) and rows["5"]["fallbacks"] == 1
    assert rows["5"]["fallback_time_s"] == pytest.approx(90.024 - 79.695)
    assert rows["1"]["fallbacks"] == 2 and rows["1"]["fallback_time_s"] == pytest.approx((70.026 - 63.228) + (90.024 - 72.006))
    for r in rows.values():
        assert r["attacked_time_s"] == pytest.approx(90.024 - 60.027)
        assert r["fallback_time_s"] <= r["attacked_time_s"]


def test_mitigation_row_for_every_commanded_vehicle_and_open_episodes_end_with_the_run():
    obs = observer({"1": [(100.0, 200.0)]})
    mit = Mitigation(obs, ("scripted",))
    for t in times(60.0, 110.0):  # commanded to the end (no hand-back)
        for vid in ("1", "5"):
            mit.policy(vid, truth(vid, t), Perceived.truth(truth(vid, t)))
        mit._last_time_s = t
    rows = {r["vehicle_id"]: r for r in mit.rows()}
    assert set(rows) == {"1", "5"}
    assert rows["5"]["fallbacks"] == 0 and rows["5"]["fallback_time_s"] == 0 and math.isnan(rows["5"]["first_fallback_s"])
    assert rows["1"]["fallback_time_s"] == pytest.approx(rows["1"]["attacked_time_s"] - (100.023 - 60.027))
