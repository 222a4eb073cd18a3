"""Detection scoring: what counts as detected, missed, false, early or late, from alarm episodes.

Pure (no SUMO): fed with each detector's alarm episodes on each watched vehicle, the ground
truth (which vehicles were attacked, in which window) and how far the attack moved what each
attacked vehicle received. Used by sumo_attacks/run/detection.py to write detection.csv (one
`VehicleScore` per detector and vehicle) and detection_summary.csv (one `RunScore` per
detector), and by the reports to aggregate runs (`aggregate`). The definitions, column by
column, are in docs/beyond.md; here they are in code:

- a **positive** is an attacked vehicle in a run; it is **not detectable** when the attack never
  moved what it received beyond the sensor noise (`Deviation.detectable`), and is then left out
  of the TPR (counted in `not_detectable`); a detectable positive is **detected** when an alarm
  rises (an episode starts) inside its attack window [onset, end);
- an alarm rising on a target before its onset is a **pre-onset alarm** (a false alarm on a
  vehicle that is about to be attacked; it neither detects nor is a false positive);
- a **negative** is a watched vehicle that is not attacked (clean); it is a **false positive**
  when at least one alarm rises on it before the first collision of the run (after a collision
  SUMO lets the vehicles overlap and alarms describe the crash). Baseline runs (no target) and
  attacked runs give separate false-positive rates;
- **latency**: detection time - onset, per detected vehicle; per run the first, the median and
  the maximum over the detected vehicles;
- **warning**: for the vehicle that caused the run's first collision (the collider), the time
  from its own first alarm rising in [onset, collision) to the collision.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

#: an attack moved a vehicle's data "beyond the sensor noise" when, at least once in its window,
#: |received - truth| of one input exceeded this many standard deviations of the on-board
#: sensor's noise on that input (sumo_attacks/detectors/sensor.py)
DETECTABLE_NOISE_SIGMAS = 1.0  # [-]


@dataclass(frozen=True)
class Episode:
    """One alarm of one detector on one vehicle: raised at `start_s`, cleared at `end_s` (None: on at the end)."""

    start_s: float
    end_s: float | None = None
    reason: str = ""


@dataclass(frozen=True)
class Deviation:
    """The largest |received - truth| of each ACC input over a vehicle's attack window.

    `forced`: the attack commanded the actuator itself (`Perceived.forced_speed_mps`, e.g. FA in
    "hold" mode); its data may be true while its motion is not, so it counts as detectable.
    """

    gap_m: float = 0.0
    leader_speed_mps: float = 0.0
    own_speed_mps: float = 0.0
    forced: bool = False

    def sigmas(self, gap_noise_m: float, speed_noise_mps: float, own_speed_noise_mps: float) -> float:
        """The largest deviation in units of the sensor noise of its input."""
        return max(self.gap_m / gap_noise_m, self.leader_speed_mps / speed_noise_mps, self.own_speed_mps / own_speed_noise_mps)

    def detectable(self, gap_noise_m: float, speed_noise_mps: float, own_speed_noise_mps: float,
                   noise_sigmas: float = DETECTABLE_NOISE_SIGMAS) -> bool:
        return self.forced or self.sigmas(gap_noise_m, speed_noise_mps, own_speed_noise_mps) > noise_sigmas


def input_deviation(truth_gap_m: float, truth_leader_mps: float, truth_own_mps: float,
                    gap_m: float, leader_mps: float, own_mps: float) -> tuple[float, float, float]:
    """|received - truth| of (gap, leader speed, own speed) at one instant; a leader seen on one
    side only (gap infinite on the other) is an infinite gap deviation, none on either side 0."""
    if math.isinf(truth_gap_m) and math.isinf(gap_m):
        dgap = 0.0
    elif math.isinf(truth_gap_m) or math.isinf(gap_m):
        dgap = math.inf
    else:
        dgap = abs(gap_m - truth_gap_m)
    return dgap, abs(leader_mps - truth_leader_mps), abs(own_mps - truth_own_mps)


@dataclass(frozen=True)
class VehicleScore:
    """One detector on one watched vehicle of one run (a row of detection.csv)."""

    vehicle_id: str
    attacked: bool
    detectable: bool  # attacked and its data moved beyond the noise (False for clean vehicles)
    first_alarm_s: float  # nan: never alarmed
    detection_s: float  # first alarm rising inside the vehicle's window; nan: none (or not attacked)
    latency_s: float  # detection_s - onset
    alarms: int
    alarm_time_s: float
    pre_onset_alarms: int  # alarms rising on a target before its onset
    false_positive: bool  # clean vehicle alarmed before the first collision
    collision_s: float  # the first collision this vehicle caused (as collider); nan: none
    warning_s: float  # collision_s - its first alarm rising in [onset, collision_s); nan: no such alarm
    reason: str


def score_vehicle(vehicle_id: str, episodes: Sequence[Episode], *, attacked: bool, detectable: bool = True,
                  onset_s: float | None = None, end_s: float | None = None, run_end_s: float,
                  first_collision_s: float | None = None, collision_s: float | None = None) -> VehicleScore:
    """Score the alarm `episodes` (in time order) of one detector on one vehicle.

    `onset_s`/`end_s`: the vehicle's attack window (for a clean vehicle of an attacked run, the
    run's window: it dates the collider's warning); `run_end_s` closes an alarm still on;
    `first_collision_s`: the run's; `collision_s`: the first collision this vehicle caused.
    """
    episodes = sorted(episodes, key=lambda e: e.start_s)
    onset = onset_s if onset_s is not None else -math.inf
    end = end_s if end_s is not None else math.inf
    in_window = [e for e in episodes if onset - 1e-9 <= e.start_s < end] if attacked and onset_s is not None else []
    detection = in_window[0].start_s if in_window else math.nan
    crash = first_collision_s if first_collision_s is not None else math.inf
    own_crash = collision_s if collision_s is not None else math.nan
    warned = [e for e in episodes if onset - 1e-9 <= e.start_s < own_crash] if collision_s is not None else []
    return VehicleScore(
        vehicle_id=vehicle_id,
        attacked=attacked,
        detectable=attacked and detectable,
        first_alarm_s=episodes[0].start_s if episodes else math.nan,
        detection_s=detection,
        latency_s=detection - onset_s if in_window else math.nan,
        alarms=len(episodes),
        alarm_time_s=sum((e.end_s if e.end_s is not None else run_end_s) - e.start_s for e in episodes),
        pre_onset_alarms=sum(e.start_s < onset - 1e-9 for e in episodes) if attacked else 0,
        false_positive=not attacked and any(e.start_s < crash for e in episodes),
        collision_s=own_crash,
        warning_s=own_crash - warned[0].start_s if warned else math.nan,
        reason=in_window[0].reason if in_window else (episodes[0].reason if episodes else ""),
    )


@dataclass(frozen=True)
class RunScore:
    """One detector over one run (a row of detection_summary.csv)."""

    attacked: int  # positives: attacked vehicles
    not_detectable: int  # of them, data never moved beyond the noise (not in the TPR)
    detectable: int
    detected: int  # detectable positives detected in their window
    not_detectable_detected: int  # not-detectable positives alarmed in their window anyway
    tpr: float  # detected / detectable; nan when no positive is detectable
    pre_onset_alarms: int  # targets with an alarm rising before their onset
    negatives: int  # clean watched vehicles
    false_positives: int
    fpr: float  # false_positives / negatives; nan when none
    detection_s: float  # the first detection (any vehicle)
    latency_s: float  # ... its latency: the fastest vehicle's
    median_latency_s: float  # over the detected vehicles
    max_latency_s: float  # the slowest detected vehicle's
    first_collision_s: float
    lead_s: float  # first collision - first detection (any vehicle)
    collider: str  # the vehicle that caused the first collision ("" none)
    collider_attacked: bool
    collider_alarm_s: float  # its first alarm rising in [onset, collision); nan: none (or not watched)
    warning_s: float  # first collision - collider_alarm_s


def score_run(vehicles: Sequence[VehicleScore], *, first_collision_s: float | None = None, collider: str = "") -> RunScore:
    """The run's numbers from the scores of one detector on every watched vehicle."""
    pos = [v for v in vehicles if v.attacked]
    neg = [v for v in vehicles if not v.attacked]
    scored = [v for v in pos if v.detectable]
    detected = [v for v in scored if not math.isnan(v.detection_s)]
    latencies = sorted(v.latency_s for v in detected)
    first = min(detected, key=lambda v: v.detection_s, default=None)
    fps = [v for v in neg if v.false_positive]
    crash = first_collision_s if first_collision_s is not None else math.nan
    hit = next((v for v in vehicles if v.vehicle_id == collider), None)
    collider_alarm = crash - hit.warning_s if hit is not None and not math.isnan(hit.warning_s) else math.nan
    return RunScore(
        attacked=len(pos),
        not_detectable=len(pos) - len(scored),
        detectable=len(scored),
        detected=len(detected),
        not_detectable_detected=sum(not v.detectable and not math.isnan(v.detection_s) for v in pos),
        tpr=len(detected) / len(scored) if scored else math.nan,
        pre_onset_alarms=sum(v.pre_onset_alarms > 0 for v in pos),
        negatives=len(neg),
        false_positives=len(fps),
        fpr=len(fps) / len(neg) if neg else math.nan,
        detection_s=first.detection_s if first else math.nan,
        latency_s=first.latency_s if first else math.nan,
        median_latency_s=statistics.median(latencies) if latencies else math.nan,
        max_latency_s=latencies[-1] if latencies else math.nan,
        first_collision_s=crash,
        lead_s=crash - first.detection_s if first else math.nan,
        collider=collider,
        collider_attacked=hit is not None and hit.attacked,
        collider_alarm_s=collider_alarm,
        warning_s=crash - collider_alarm,
    )


# --------------------------------------------------------------------------- over many runs


def _num(x) -> float:
    if isinstance(x, bool):
        return float(x)
    if isinstance(x, (int, float)):
        return float(x)
    try:
        return float(x) if x not in (None, "") else math.nan
    except (TypeError, ValueError):
        return math.nan


def _mean(xs: Sequence[float]) -> float:
    return sum(xs) / len(xs) if xs else math.nan


def _median(xs: Sequence[float]) -> float:
    return statistics.median(xs) if xs else math.nan


def aggregate(summaries: Iterable[Mapping], vehicles: Iterable[Mapping] = ()) -> dict:
    """Numbers over several runs of one detector (e.g. one attack family), both per run and per vehicle.

    `summaries`: their detection_summary.csv rows (text or numbers); `vehicles`: their
    detection.csv rows (for the per-vehicle latencies; optional). Per run: the mean of the runs'
    rates (a run with no detectable positive, or no negative, has none and is left out); per
    vehicle: the pooled counts (detected / detectable, false positives / negatives).
    """
    rows = list(summaries)
    attacked = [r for r in rows if _num(r.get("attacked")) > 0]
    baseline = [r for r in rows if _num(r.get("attacked")) == 0]
    tot = lambda key, rs=rows: int(sum(_num(r.get(key)) for r in rs if not math.isnan(_num(r.get(key)))))
    detectable, detected = tot("detectable"), tot("detected")
    tprs = [_num(r.get("tpr")) for r in rows if not math.isnan(_num(r.get("tpr")))]
    out = {
        "runs": len(rows),
        "attacked_runs": len(attacked),
        "baseline_runs": len(baseline),
        "positives": tot("attacked"),
        "not_detectable": tot("not_detectable"),
        "not_detectable_runs": sum(_num(r.get("attacked")) > 0 and _num(r.get("detectable")) == 0 for r in rows),
        "detectable": detectable,
        "detected": detected,
        "tpr_per_vehicle": detected / detectable if detectable else math.nan,
        "tpr_per_run": _mean(tprs),
        "tpr_runs": len(tprs),
        "pre_onset_alarms": tot("pre_onset_alarms"),
    }
    for kind, rs in (("attacked", attacked), ("baseline", baseline)):
        neg, fps = tot("negatives", rs), tot("false_positives", rs)
        out[f"fpr_{kind}_per_vehicle"] = fps / neg if neg else math.nan
        out[f"fpr_{kind}_per_run"] = _mean([_num(r.get("fpr")) for r in rs if not math.isnan(_num(r.get("fpr")))])
        out[f"false_positives_{kind}"] = fps
        out[f"negatives_{kind}"] = neg
    lat = sorted(_num(v.get("latency_s")) for v in vehicles
                 if str(v.get("detectable", "")).lower() == "true" and not math.isnan(_num(v.get("latency_s"))))
    out["median_latency_s"] = _median(lat)  # per detected vehicle
    out["max_latency_s"] = lat[-1] if lat else math.nan
    out["median_first_latency_s"] = _median([_num(r.get("latency_s")) for r in rows if not math.isnan(_num(r.get("latency_s")))])  # per run
    crashed = [r for r in rows if not math.isnan(_num(r.get("first_collision_s")))]
    warned = [_num(r.get("warning_s")) for r in crashed if not math.isnan(_num(r.get("warning_s")))]
    out["collided_runs"] = len(crashed)
    out["detected_before_collision"] = sum(_num(r.get("lead_s")) > 0 for r in crashed)
    out["collider_warned"] = sum(w > 0 for w in warned)
    out["median_warning_s"] = _median(warned)
    out["min_warning_s"] = min(warned) if warned else math.nan
    return out
