"""Detection in a run: feed every watched vehicle's received leader data to the detectors.

`DetectionObserver` is a step controller (the runner calls `after_step` every step). Attacked
vehicles are observed through the attack controller's `on_command` hook (truth and what the
attack made the ACC receive); every other watched vehicle (the ACC vehicles, which receive V2V
messages) is perceived through the session and receives the truth. So a baseline run, where no
vehicle is under the controller, still feeds clean data of every ACC vehicle to the detectors
and gives their false-positive rate.

After the run `finish` writes, into the run folder:
- `detection.csv`: one row per detector and watched vehicle (first alarm, detection time after
  the onset, number of alarms, time in alarm);
- `detection_summary.csv`: one row per detector: detection time and latency, true and false
  positive rates over the vehicles, and the first collision time next to the detection time.

A true positive is an attacked vehicle whose alarm rises inside the attack window; a false
positive an unattacked watched vehicle with an alarm before the first collision (if any).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from sumo_attacks.detectors import Detector, Observation, build_detector
from sumo_attacks.core.idm import IdmParams
from sumo_attacks.run.outputs import csv_text, write_text_atomic
from sumo_attacks.core.perception import Perceived, Perception

DEFAULT_DETECTORS = ("consistency", "plausibility", "residual")
DETECTION_FILE = "detection.csv"
SUMMARY_FILE = "detection_summary.csv"
DETECTION_COLUMNS = ("detector", "vehicle_id", "attacked", "first_alarm_s", "detection_s", "latency_s", "alarms", "alarm_time_s", "reason")
SUMMARY_COLUMNS = (
    "detector", "onset_s", "attacked", "detected", "tpr", "negatives", "false_positives", "fpr",
    "detection_s", "latency_s", "first_collision_s", "collision_after_onset_s", "lead_s",
)


@dataclass
class _Track:
    """Alarm history of one detector on one vehicle."""

    on_since_s: float | None = None
    episodes: list[tuple[float, float | None, str]] = field(default_factory=list)
    reason: str = ""

    def update(self, time_s: float, on: bool, reason: str) -> None:
        if on and self.on_since_s is None:
            self.on_since_s, self.reason = time_s, reason
        elif not on and self.on_since_s is not None:
            self.episodes.append((self.on_since_s, time_s, self.reason))
            self.on_since_s = None

    def all_episodes(self) -> list[tuple[float, float | None, str]]:
        return self.episodes + ([(self.on_since_s, None, self.reason)] if self.on_since_s is not None else [])


@dataclass
class DetectionObserver:
    detectors: Sequence[Detector]
    watched: Sequence[str]  # vehicles whose received data are monitored (the ACC vehicles)
    idm_for: Callable[[str], IdmParams]
    attacked: Sequence[str] = ()  # ground truth: the attack's targets (empty for the baseline)
    onset_s: float | None = None
    end_s: float | None = None
    lookahead_m: float = 1000.0

    _monitors: dict = field(default_factory=dict, init=False)
    _tracks: dict = field(default_factory=dict, init=False)
    _state: dict = field(default_factory=dict, init=False)  # vid -> (time_s, {detector: on})
    _end_time_s: float = field(default=0.0, init=False)

    def __post_init__(self) -> None:
        self._watched = set(self.watched) | set(self.attacked)

    # hooks ----------------------------------------------------------------------------------
    def attach(self, controller) -> None:
        """Chain into the attack controller's on_command (the runner calls this before the run)."""
        if controller is None:
            return
        previous = controller.on_command

        def on_command(vid: str, truth: Perception, received: Perceived, accel: float) -> None:
            self.observe(vid, truth, received)
            if previous is not None:
                previous(vid, truth, received, accel)

        controller.on_command = on_command

    def after_step(self, session) -> None:
        t = session.time_s
        self._end_time_s = t
        for vid in self._watched:  # read through subscriptions; no poll of the whole fleet
            seen = self._state.get(vid)
            if seen is not None and seen[0] == t:
                continue  # observed through the controller in this step
            truth = session.perceive(vid, 1, self.lookahead_m)
            if truth is None:
                continue
            self.observe(vid, truth, Perceived.truth(truth))

    # detection ------------------------------------------------------------------------------
    def observe(self, vid: str, truth: Perception, received: Perceived) -> dict[str, bool]:
        """Feed one observation to every detector (once per vehicle and instant); the alarm states."""
        seen = self._state.get(vid)
        if seen is not None and seen[0] == truth.time_s:
            return seen[1]
        obs = Observation(truth.time_s, vid, truth, received, self.idm_for(vid))
        states = {}
        for det in self.detectors:
            key = (det.name, vid)
            mon = self._monitors.get(key)
            if mon is None:
                mon = self._monitors[key] = det.monitor(vid)
                self._tracks[key] = _Track()
            on = mon.update(obs)
            self._tracks[key].update(obs.time_s, on, mon.reason)
            states[det.name] = on
        self._state[vid] = (truth.time_s, states)
        return states

    def alarm_on(self, vid: str, names: Sequence[str]) -> bool:
        seen = self._state.get(vid)
        return seen is not None and any(seen[1].get(n, False) for n in names)

    # results --------------------------------------------------------------------------------
    def rows(self) -> list[dict]:
        attacked = set(self.attacked)
        out = []
        for (name, vid), track in sorted(self._tracks.items(), key=lambda kv: (kv[0][0], _vkey(kv[0][1]))):
            episodes = track.all_episodes()
            first = episodes[0][0] if episodes else math.nan
            in_window = [e for e in episodes if self._in_window(e[0])] if vid in attacked else []
            detection = in_window[0][0] if in_window else math.nan
            alarm_time = sum((end if end is not None else self._end_time_s) - start for start, end, _ in episodes)
            out.append({
                "detector": name,
                "vehicle_id": vid,
                "attacked": vid in attacked,
                "first_alarm_s": first,
                "detection_s": detection,
                "latency_s": detection - self.onset_s if self.onset_s is not None and not math.isnan(detection) else math.nan,
                "alarms": len(episodes),
                "alarm_time_s": alarm_time,
                "reason": (in_window[0][2] if in_window else (episodes[0][2] if episodes else "")),
            })
        return out

    def _in_window(self, t: float) -> bool:
        return self.onset_s is not None and self.onset_s - 1e-9 <= t < (self.end_s if self.end_s is not None else math.inf)

    def summary(self, first_collision_s: float | None) -> list[dict]:
        rows = self.rows()
        out = []
        for det in self.detectors:
            mine = [r for r in rows if r["detector"] == det.name]
            pos = [r for r in mine if r["attacked"]]
            neg = [r for r in mine if not r["attacked"]]
            detected = [r for r in pos if not math.isnan(r["detection_s"])]
            # after a collision SUMO lets the vehicles overlap (collision.action warn): alarms
            # raised then describe a crash, not a false positive
            fps = [r for r in neg if r["alarms"] > 0 and (first_collision_s is None or r["first_alarm_s"] < first_collision_s)]
            detection = min((r["detection_s"] for r in detected), default=math.nan)
            collision = first_collision_s if first_collision_s is not None else math.nan
            out.append({
                "detector": det.name,
                "onset_s": self.onset_s if self.onset_s is not None else math.nan,
                "attacked": len(pos),
                "detected": len(detected),
                "tpr": len(detected) / len(pos) if pos else math.nan,
                "negatives": len(neg),
                "false_positives": len(fps),
                "fpr": len(fps) / len(neg) if neg else math.nan,
                "detection_s": detection,
                "latency_s": detection - self.onset_s if self.onset_s is not None else math.nan,
                "first_collision_s": collision,
                "collision_after_onset_s": collision - self.onset_s if self.onset_s is not None else math.nan,
                "lead_s": collision - detection,  # > 0: the detector fired this long before the crash
            })
        return out

    def describe(self) -> dict:
        return {"kind": "detection", "detectors": [{"name": d.name, "params": dataclasses.asdict(d)} for d in self.detectors],
                "watched": sorted(self._watched, key=_vkey)}

    def finish(self, out_dir: Path, first_collision_s: float | None) -> None:
        write_text_atomic(Path(out_dir) / DETECTION_FILE, csv_text(DETECTION_COLUMNS, self.rows()))
        write_text_atomic(Path(out_dir) / SUMMARY_FILE, csv_text(SUMMARY_COLUMNS, self.summary(first_collision_s)))


def _vkey(vid: str) -> tuple:
    return (0, int(vid), "") if vid.isdigit() else (1, 0, vid)


def detection_observer(scenario, detectors: Sequence[str | Detector] = DEFAULT_DETECTORS, params: dict | None = None) -> DetectionObserver:
    """The observer of a ring scenario: watches its ACC vehicles (and targets); ground truth from its attack.

    `params` maps a detector name to its parameters, e.g. {"consistency": {"gap_noise_m": 1.0}}.
    """
    from sumo_attacks.sumo.demand import fleet_types

    params = params or {}
    built = [d if isinstance(d, Detector) else build_detector(d, params.get(d)) for d in detectors]
    types = fleet_types(scenario)
    idm = {vid: vtype.idm for vid, vtype in types.items()}  # built once: looked up every vehicle and step
    acc = [str(k) for k in scenario.fleet.acc_vehicles]
    attacked = tuple(scenario.attack.targets) if scenario.attack.name != "none" else ()
    start, end = scenario.attack.window_s
    return DetectionObserver(
        detectors=built,
        watched=acc,
        idm_for=idm.__getitem__,
        attacked=attacked,
        onset_s=start if attacked else None,
        end_s=end if attacked else None,
        lookahead_m=scenario.simulation.lookahead_m,
    )
