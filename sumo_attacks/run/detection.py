"""Detection in a run: feed every watched vehicle's received leader data to the detectors.

`DetectionObserver` is a step controller (the runner calls `after_step` every step). Attacked
vehicles are observed through the attack controller's command hooks (`add_command_hook`) (truth and what the
attack made the ACC receive); every other watched vehicle (the ACC vehicles, which receive V2V
messages) is perceived through the session and receives the truth. So a baseline run, where no
vehicle is under the controller, still feeds clean data of every ACC vehicle to the detectors
and gives their false-positive rate. Inside the attack window it also records how far the
attack moved each vehicle's inputs from the truth (`scoring.Deviation`).

Observations are recorded as rows; the detectors run over each vehicle's whole stream after the
run, vectorised (`Detector.series`, the same alarms as the per-step monitors), except those in
`online` (the mitigation's), which also run step by step because the run acts on their alarm.

After the run `finish` writes, into the run folder (scored by sumo_attacks/core/scoring.py;
every column in docs/beyond.md):
- `detection.csv`: one row per detector and watched vehicle (first alarm, detection time and
  latency, alarms, pre-onset alarms, false positive, the input deviations and whether they
  make the attack detectable, the collision it caused and the warning its alarm gave);
- `detection_summary.csv`: one row per detector: TPR over the detectable attacked vehicles,
  FPR over the clean ones, first/median/max latency, and the first collision with the warning
  the collider's own alarm gave.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from pathlib import Path
from types import MappingProxyType
from typing import Callable, Sequence

from sumo_attacks.core import scoring
from sumo_attacks.detectors import Detector, Observation, build_detector
from sumo_attacks.detectors.sensor import OnboardSensor
from sumo_attacks.detectors.base import series_by_monitor
from sumo_attacks.detectors.stream import ObservationStream, observation_row
from sumo_attacks.core.idm import IdmParams
from sumo_attacks.run.outputs import csv_text, write_text_atomic
from sumo_attacks.core.perception import Perceived, Perception
from sumo_attacks.sumo.demand import fleet_types

DEFAULT_DETECTORS = ("consistency", "plausibility", "residual")
DETECTION_FILE = "detection.csv"
SUMMARY_FILE = "detection_summary.csv"
DETECTION_COLUMNS = (
    "detector", "vehicle_id", "attacked", "first_alarm_s", "detection_s", "latency_s", "alarms", "alarm_time_s",
    "pre_onset_alarms", "false_positive", "max_gap_dev_m", "max_leader_speed_dev_mps", "max_own_speed_dev_mps",
    "deviation_sigmas", "detectable", "collision_s", "warning_s", "reason",
)
SUMMARY_COLUMNS = (
    "detector", "onset_s", "attacked", "not_detectable", "detectable", "detected", "not_detectable_detected", "tpr",
    "pre_onset_alarms", "negatives", "false_positives", "fpr", "detection_s", "latency_s", "median_latency_s",
    "max_latency_s", "first_collision_s", "collision_after_onset_s", "lead_s", "collider", "collider_attacked",
    "collider_alarm_s", "warning_s",
)


#: the alarm states of an observation no online detector looked at (shared: never written to)
_NO_ALARMS = MappingProxyType({})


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
    sensor: OnboardSensor = field(default_factory=OnboardSensor)  # its noise says what "beyond the noise" means
    #: detectors whose alarm is needed while the run goes (the mitigation's); the others run
    #: over each vehicle's whole recorded stream at the end (Detector.series, vectorised)
    online: frozenset = frozenset()

    _monitors: dict = field(default_factory=dict, init=False)
    _tracks: dict = field(default_factory=dict, init=False)
    _state: dict = field(default_factory=dict, init=False)  # vid -> (time_s, {detector: on})
    _end_time_s: float = field(default=0.0, init=False)
    _deviation: dict = field(default_factory=dict, init=False)  # vid -> [gap, leader speed, own speed, forced] maxima in the window
    _rows: dict = field(default_factory=dict, init=False)  # vid -> recorded observations (stream.observation_row)
    _series_done: bool = field(default=True, init=False)  # the deferred detectors' tracks are up to date

    def __post_init__(self) -> None:
        self._watched = set(self.watched) | set(self.attacked)
        self.online = frozenset(self.online)

    # hooks ----------------------------------------------------------------------------------
    def attach(self, controller) -> None:
        """Hook into the attack controller's commands (the runner calls this before the run)."""
        if controller is None:
            return
        controller.add_command_hook(lambda vid, truth, received, accel: self.observe(vid, truth, received))

    def after_step(self, session) -> None:
        t = session.time_s
        self._end_time_s = t
        state, rows_of, lookahead = self._state, self._rows, self.lookahead_m
        if self.online:
            for vid in self._watched:  # read through subscriptions; no poll of the whole fleet
                seen = state.get(vid)
                if seen is not None and seen[0] == t:
                    continue  # observed through the controller in this step
                truth = session.perceive(vid, 1, lookahead)
                if truth is not None:
                    self.observe(vid, truth, Perceived.truth(truth))
            return
        read = session.leader_state
        for vid in self._watched:
            seen = state.get(vid)
            if seen is not None and seen[0] == t:
                continue
            # observe(vid, truth, Perceived.truth(truth)) without building the Perception and the
            # Perceived: this runs for every watched vehicle and step
            seen_now = read(vid, lookahead)
            if seen_now is None:
                continue
            now, v, gap, leader = seen_now
            rows = rows_of.get(vid)
            if rows is None:
                rows = rows_of[vid] = []
            rows.append((now, v, gap, leader, v, gap, leader - v, False))
            state[vid] = (now, _NO_ALARMS)
            self._series_done = False

    # detection ------------------------------------------------------------------------------
    def observe(self, vid: str, truth: Perception, received: Perceived) -> dict[str, bool]:
        """Record one observation (once per vehicle and instant) and feed it to the online
        detectors; their alarm states (the others are run over the whole stream at the end)."""
        seen = self._state.get(vid)
        if seen is not None and seen[0] == truth.time_s:
            return seen[1]
        rows = self._rows.get(vid)
        if rows is None:
            rows = self._rows[vid] = []
        rows.append(observation_row(truth, received))
        self._series_done = False
        states = {}
        if not self.online:
            self._state[vid] = (truth.time_s, states)
            return states
        obs = Observation(truth.time_s, vid, truth, received, self.idm_for(vid))
        for det in self.detectors:
            if det.name not in self.online:
                continue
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

    def _run_series(self) -> None:
        """The deferred detectors over every vehicle's recorded stream, and the input deviations."""
        if self._series_done:
            return
        for vid, rows in self._rows.items():
            stream = ObservationStream.from_rows(vid, self.idm_for(vid), rows)
            self._deviation.pop(vid, None)
            dev = window_deviation(stream, self.onset_s, self.end_s) if self.onset_s is not None else None
            if dev is not None:
                self._deviation[vid] = dev
            for det in self.detectors:
                if det.name in self.online:
                    continue
                track = self._tracks[(det.name, vid)] = _Track()
                series = det.series(stream) if hasattr(det, "series") else series_by_monitor(det, stream)  # a bare monitor maker
                track.episodes = series.episodes(stream.time_s)
        self._series_done = True

    def deviation(self, vid: str) -> scoring.Deviation | None:
        """How far the attack moved `vid`'s inputs in the window (None: not observed in a window)."""
        self._run_series()
        dev = self._deviation.get(vid)
        return scoring.Deviation(*dev) if dev is not None else None

    def alarm_on(self, vid: str, names: Sequence[str]) -> bool:
        seen = self._state.get(vid)
        return seen is not None and any(seen[1].get(n, False) for n in names)

    # results --------------------------------------------------------------------------------
    def scores(self, collisions: Sequence = (), first_collision_s: float | None = None) -> dict[str, list[scoring.VehicleScore]]:
        """Per detector, the score of every watched vehicle (`collisions`: the run's, in time order,
        each with `time_s` and `collider`; without them, `first_collision_s`)."""
        self._run_series()
        attacked = set(self.attacked)
        first_collision = collisions[0].time_s if collisions else first_collision_s
        caused: dict[str, float] = {}
        for c in collisions:
            caused.setdefault(str(c.collider), c.time_s)
        sigmas = (self.sensor.gap_noise_m, self.sensor.speed_noise_mps, self.sensor.own_speed_noise_mps)
        out: dict[str, list[scoring.VehicleScore]] = {d.name: [] for d in self.detectors}
        for (name, vid), track in sorted(self._tracks.items(), key=lambda kv: (kv[0][0], _vkey(kv[0][1]))):
            episodes = [scoring.Episode(a, b, r) for a, b, r in track.all_episodes()]
            dev = self.deviation(vid)
            out[name].append(scoring.score_vehicle(
                vid, episodes, attacked=vid in attacked, detectable=dev is not None and dev.detectable(*sigmas),
                onset_s=self.onset_s, end_s=self.end_s, run_end_s=self._end_time_s,
                first_collision_s=first_collision, collision_s=caused.get(vid)))
        return out

    def rows(self, collisions: Sequence = (), first_collision_s: float | None = None) -> list[dict]:
        sigmas = (self.sensor.gap_noise_m, self.sensor.speed_noise_mps, self.sensor.own_speed_noise_mps)
        out = []
        for name, scores in self.scores(collisions, first_collision_s).items():
            for v in scores:
                dev = self.deviation(v.vehicle_id)
                out.append({
                    "detector": name, "vehicle_id": v.vehicle_id, "attacked": v.attacked, "first_alarm_s": v.first_alarm_s,
                    "detection_s": v.detection_s, "latency_s": v.latency_s, "alarms": v.alarms, "alarm_time_s": v.alarm_time_s,
                    "pre_onset_alarms": v.pre_onset_alarms, "false_positive": v.false_positive,
                    "max_gap_dev_m": dev.gap_m if dev else math.nan,
                    "max_leader_speed_dev_mps": dev.leader_speed_mps if dev else math.nan,
                    "max_own_speed_dev_mps": dev.own_speed_mps if dev else math.nan,
                    "deviation_sigmas": dev.sigmas(*sigmas) if dev else math.nan,
                    "detectable": v.detectable, "collision_s": v.collision_s, "warning_s": v.warning_s, "reason": v.reason,
                })
        return out

    def summary(self, first_collision_s: float | None, collisions: Sequence = ()) -> list[dict]:
        collider = str(collisions[0].collider) if collisions else ""
        out = []
        for name, scores in self.scores(collisions, first_collision_s).items():
            r = scoring.score_run(scores, first_collision_s=first_collision_s, collider=collider)
            row = {"detector": name, "onset_s": self.onset_s if self.onset_s is not None else math.nan,
                   **dataclasses.asdict(r)}
            row["collision_after_onset_s"] = r.first_collision_s - self.onset_s if self.onset_s is not None else math.nan
            out.append(row)
        return out

    def describe(self) -> dict:
        return {"kind": "detection", "detectors": [{"name": d.name, "params": dataclasses.asdict(d)} for d in self.detectors],
                "watched": sorted(self._watched, key=_vkey)}

    def finish(self, out_dir: Path, first_collision_s: float | None, collisions: Sequence = ()) -> None:
        """Write detection.csv and detection_summary.csv; `collisions` (the run's, in time order)
        name the colliders the warnings are tied to."""
        write_text_atomic(Path(out_dir) / DETECTION_FILE, csv_text(DETECTION_COLUMNS, self.rows(collisions, first_collision_s)))
        write_text_atomic(Path(out_dir) / SUMMARY_FILE, csv_text(SUMMARY_COLUMNS, self.summary(first_collision_s, collisions)))


def window_deviation(stream: ObservationStream, onset_s: float, end_s: float | None) -> list | None:
    """[gap, leader speed, own speed, forced] of `scoring.input_deviation` at their maxima over
    the stream's instants in the attack window (None: none there)."""
    t = stream.time_s
    inside = (onset_s - 1e-9 <= t) & (t < (end_s if end_s is not None else math.inf))
    if not inside.any():
        return None
    gap, rx_gap = stream.gap_m[inside], stream.rx_gap_m[inside]
    with np.errstate(invalid="ignore"):
        one_side = np.isinf(gap) != np.isinf(rx_gap)
        dgap = np.where(np.isinf(gap) & np.isinf(rx_gap), 0.0, np.where(one_side, math.inf, np.abs(rx_gap - gap)))
    devs = (dgap, np.abs(stream.rx_leader_speed_mps[inside] - stream.leader_speed_mps[inside]),
            np.abs(stream.rx_speed_mps[inside] - stream.speed_mps[inside]))
    # a running maximum from 0 that NaN never raises, as the per-step `now > max` did
    return [float(np.max(np.where(d > 0.0, d, 0.0))) for d in devs] + [bool(stream.forced[inside].any())]


def _vkey(vid: str) -> tuple:
    return (0, int(vid), "") if vid.isdigit() else (1, 0, vid)


def detection_observer(scenario, detectors: Sequence[str | Detector] = DEFAULT_DETECTORS, params: dict | None = None) -> DetectionObserver:
    """The observer of a ring scenario: watches its ACC vehicles (and targets); ground truth from its attack.

    `params` maps a detector name to its parameters, e.g. {"consistency": {"gap_noise_m": 1.0}}.
    """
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
