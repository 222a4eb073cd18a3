"""`plausibility`: kinematic plausibility checks of consecutive messages (no sensor needed)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sumo_attacks.attacks.base import param
from sumo_attacks.detectors.base import Detector, Observation, register


@register
@dataclass(frozen=True)
class KinematicPlausibility(Detector):
    """Alarm for hold_s after any message fails one of the checks of VeReMi-style detectors
    (van der Heijden et al. 2018; Kamel et al. 2020, F2MD):

    - position/speed consistency: s_k - s_{k-1} = (v_l,k - v_k) dt within position_tolerance_m
      (SUMO moves vehicles by x += v(t + dt) dt, so clean data satisfy it exactly);
    - acceleration bounds: (v_l,k - v_l,k-1) / dt within [-max_decel_mps2, max_accel_mps2];
    - range: 0 <= v_l <= max_speed_mps and s >= 0 (no overlap with the own vehicle);
    - freshness: a message must not stay bit-identical for max_age_s while it reports
      |dv| > 0.1 m/s (a gap that must change but does not is a stale message);
    - sudden appearance: a first message (or the first after none) closer than appear_gap_m.
    """

    name = "plausibility"
    summary = "consistency of consecutive messages, acceleration bounds, freshness, sudden appearance"

    position_tolerance_m: float = param(0.5, "m", "tolerated gap inconsistency between consecutive messages", minimum=0.0)
    max_accel_mps2: float = param(6.0, "m/s^2", "largest plausible leader acceleration", minimum=0.0)
    max_decel_mps2: float = param(10.0, "m/s^2", "largest plausible leader deceleration", minimum=0.0)
    max_speed_mps: float = param(70.0, "m/s", "largest plausible leader speed", minimum=0.0)
    max_age_s: float = param(0.5, "s", "longest a changing message may stay identical", minimum=0.0)
    appear_gap_m: float = param(10.0, "m", "a new leader first heard closer than this is implausible", minimum=0.0)
    hold_s: float = param(1.0, "s", "the alarm stays on this long after the last failed check", minimum=0.0)

    def monitor(self, vehicle_id: str) -> "_PlausibilityMonitor":
        return _PlausibilityMonitor(self)


class _PlausibilityMonitor:
    def __init__(self, config: KinematicPlausibility):
        self.config = config
        self.reason = ""
        self._last: Observation | None = None
        self._changed_s: float | None = None
        self._failed_s: float | None = None
        self._failed_why = ""

    def failed_check(self, obs: Observation, last: Observation | None) -> str:
        c = self.config
        rx = obs.received
        gap, vl = rx.gap_m, obs.received_leader_speed_mps
        heard = math.isfinite(gap)
        if not heard:
            return ""
        if vl < -1e-9 or vl > c.max_speed_mps:
            return "speed range"
        if gap < 0.0:
            return "overlap"
        if last is None or not math.isfinite(last.received.gap_m):
            return "sudden appearance" if gap < c.appear_gap_m else ""
        dt = obs.time_s - last.time_s
        if dt <= 0.0:
            return ""
        accel = (vl - last.received_leader_speed_mps) / dt
        if accel > c.max_accel_mps2 + 1e-9 or accel < -c.max_decel_mps2 - 1e-9:
            return "acceleration"
        expected = last.received.gap_m + (vl - rx.speed_mps) * dt
        if abs(gap - expected) > c.position_tolerance_m:
            return "position/speed consistency"
        if self._changed_s is not None and obs.time_s - self._changed_s >= c.max_age_s and abs(rx.relative_speed_mps) > 0.1:
            return "freshness"
        return ""

    def update(self, obs: Observation) -> bool:
        last = self._last
        same = last is not None and (last.received.gap_m, last.received_leader_speed_mps) == (obs.received.gap_m, obs.received_leader_speed_mps)
        if not same:
            self._changed_s = obs.time_s
        why = self.failed_check(obs, last)
        self._last = obs
        if why:
            if self._failed_s is None or obs.time_s - self._failed_s > self.config.hold_s:
                self._failed_why = why
            self._failed_s = obs.time_s
        on = self._failed_s is not None and obs.time_s - self._failed_s <= self.config.hold_s + 1e-9
        self.reason = self._failed_why if on else ""
        return on
