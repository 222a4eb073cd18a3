"""`residual`: model-based residual, observed vs IDM-predicted acceleration, with a two-sided CUSUM."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sumo_attacks.attacks.base import param
from sumo_attacks.detectors.base import Detector, Observation, register
from sumo_attacks.detectors.sensor import OnboardSensor
from sumo_attacks.core.idm import clamp, idm_acceleration_mps2
from sumo_attacks.detectors.stream import AlarmSeries, ObservationStream, idm_acceleration, idm_free_term, py_max, py_min, py_pow


@register
@dataclass(frozen=True)
class ModelResidual(Detector):
    """r_k = a_obs,k - a_IDM,k-1,  S+_k = max(0, S+_{k-1} + r_k - drift),  S-_k = max(0, S-_{k-1} - r_k - drift).

    a_obs is the vehicle's own measured acceleration (odometry, (v_k - v_{k-1}) / dt); a_IDM the
    acceleration its own IDM gives on the on-board sensor's view of the true leader, one step
    before (the command of step k-1 is the speed of step k), clamped as the controller clamps.
    An ACC acting on falsified data accelerates differently from what its model predicts on the
    truth; the CUSUM (Page 1954), the change detector of model-based misbehavior detection,
    adds up small persistent residuals and forgets noise below `drift_mps2`. Alarm while
    max(S+, S-) > threshold; the sums decay at `drift_mps2` per sample once the data agree again.

    The sensor noise makes the prediction noisier at short gaps (the IDM's interaction term goes
    with 1 / s^2), so the allowance is drift + noise_sigmas x sigma_a, with sigma_a the spread of
    the prediction under one standard deviation of gap and leader-speed noise (finite differences).
    """

    name = "residual"
    summary = "own acceleration vs IDM prediction on the sensor view of the true leader (CUSUM)"

    gap_noise_m: float = param(0.5, "m", "sensor noise of the ranged gap", minimum=0.0)
    speed_noise_mps: float = param(0.3, "m/s", "sensor noise of the ranged leader speed", minimum=0.0)
    range_m: float = param(150.0, "m", "sensor range", minimum=0.0)
    drift_mps2: float = param(0.3, "m/s^2", "CUSUM allowance: residuals below it are noise", minimum=0.0)
    noise_sigmas: float = param(2.0, "", "the allowance also grows by this many standard deviations of the prediction", minimum=0.0)
    threshold_mps2: float = param(3.0, "m/s^2", "CUSUM alarm threshold (sum over samples)", minimum=0.0)
    cap_factor: float = param(2.0, "", "the sums are capped at cap_factor x threshold, so the alarm clears soon after the attack", minimum=1.0)
    emergency_decel_mps2: float = param(9.0, "m/s^2", "the controller's braking limit (clamp of the prediction)", minimum=0.0)
    seed: int = param(0, "", "seed of the sensor noise")

    def monitor(self, vehicle_id: str) -> "_ResidualMonitor":
        return _ResidualMonitor(self, self._sensor())

    def _sensor(self) -> OnboardSensor:
        return OnboardSensor(self.gap_noise_m, self.speed_noise_mps, 0.0, self.range_m, self.seed)

    def series(self, stream: ObservationStream) -> AlarmSeries:
        """`monitor` over a whole stream: the predictions vectorised, the CUSUM a loop over floats."""
        n = len(stream)
        p = stream.idm
        t, v = stream.time_s, stream.speed_mps
        if p is not None and n:
            dt = np.concatenate(([np.nan], np.diff(t)))  # the predictions of sample 0 are never used
            _, gap, leader, seen = self._sensor().read_many(stream.vehicle_id, t, v, stream.gap_m, stream.leader_speed_mps,
                                                            stream.noise(self.seed))
            free = idm_free_term(p, v)

            def accel(gap_m, leader_mps):
                with np.errstate(invalid="ignore", divide="ignore"):
                    raw = idm_acceleration(p, v, gap_m, leader_mps - v, free)
                    a = py_min(py_max(raw, -self.emergency_decel_mps2), p.accel_mps2)
                    return py_max(a, -v / dt)  # speeds do not go below zero

            a = accel(np.where(seen, gap, np.inf), np.where(seen, leader, v))
            da_gap = accel(gap + self.gap_noise_m, leader) - a
            da_speed = accel(gap, leader + self.speed_noise_mps) - a
            sigma = np.where(seen, py_pow(py_pow(da_gap, 2) + py_pow(da_speed, 2), 0.5), 0.0)
            predicted, spread = a.tolist(), sigma.tolist()
        else:
            predicted = spread = None
        cap = self.cap_factor * self.threshold_mps2
        if predicted is not None and n > 1 and bool(np.all(t[1:] > t[:-1])):
            return self._cusum(t, v, predicted, spread, cap)
        high = low = 0.0
        last_t: float | None = None
        last_v = 0.0
        current: int | None = None  # the sample whose prediction the next residual uses
        on, reasons = [], []
        for k, (tk, vk) in enumerate(zip(t.tolist(), v.tolist())):
            if last_t is not None and tk > last_t:
                if current is not None:
                    r = (vk - last_v) / (tk - last_t) - predicted[current]
                    allowance = self.drift_mps2 + self.noise_sigmas * spread[current]
                    high = min(cap, max(0.0, high + r - allowance))
                    low = min(cap, max(0.0, low - r - allowance))
                current = k if predicted is not None else None
            last_t, last_v = tk, vk
            state = max(high, low) > self.threshold_mps2
            on.append(state)
            reasons.append(("accelerates more than predicted" if high >= low else "brakes more than predicted") if state else "")
        return AlarmSeries(np.array(on, dtype=bool), reasons)

    def _cusum(self, t: np.ndarray, v: np.ndarray, predicted: list[float], spread: list[float], cap: float) -> AlarmSeries:
        """The loop of `series` for times that only grow (every run's): the residual of sample k >= 2
        uses the prediction of sample k - 1 (sample 0's is never used), so the residuals and
        allowances are arrays and only the sums, which clamp, stay a loop over floats (the same
        floats, added in the same order)."""
        residual = ((v[2:] - v[1:-1]) / (t[2:] - t[1:-1]) - np.asarray(predicted[1:-1])).tolist()
        allowance = (self.drift_mps2 + self.noise_sigmas * np.asarray(spread[1:-1])).tolist()
        high = low = 0.0
        highs, lows = [0.0, 0.0], [0.0, 0.0]  # samples 0 and 1 have no residual
        for r, a in zip(residual, allowance):
            h = high + r - a
            h = h if h > 0.0 else 0.0  # max(0.0, h)
            high = h if h < cap else cap  # min(cap, h)
            lo = low - r - a
            lo = lo if lo > 0.0 else 0.0
            low = lo if lo < cap else cap
            highs.append(high)
            lows.append(low)
        high_s, low_s = np.array(highs), np.array(lows)
        on = (high_s > self.threshold_mps2) | (low_s > self.threshold_mps2)  # max(high, low) > threshold
        reasons = [""] * len(highs)
        for k in np.flatnonzero(on).tolist():
            reasons[k] = "accelerates more than predicted" if highs[k] >= lows[k] else "brakes more than predicted"
        return AlarmSeries(on, reasons)


class _ResidualMonitor:
    def __init__(self, config: ModelResidual, sensor: OnboardSensor):
        self.config = config
        self.sensor = sensor
        self.reason = ""
        self.high = 0.0
        self.low = 0.0
        self._last_time_s: float | None = None
        self._last_speed_mps = 0.0
        self._predicted_mps2: tuple[float, float] | None = None

    def _accel(self, obs: Observation, dt_s: float, gap_m: float, leader_speed_mps: float) -> float:
        v = obs.truth.speed_mps
        raw = idm_acceleration_mps2(obs.idm, v, gap_m, leader_speed_mps - v)
        a = clamp(raw, -self.config.emergency_decel_mps2, obs.idm.accel_mps2)
        return max(a, -v / dt_s)  # speeds do not go below zero

    def predict(self, obs: Observation, dt_s: float) -> tuple[float, float] | None:
        """(predicted acceleration, its standard deviation under the sensor noise)."""
        if obs.idm is None:
            return None
        reading = self.sensor.read(obs.truth)
        v = obs.truth.speed_mps
        if reading.gap_m is None:
            return self._accel(obs, dt_s, float("inf"), v), 0.0
        a = self._accel(obs, dt_s, reading.gap_m, reading.leader_speed_mps)
        c = self.config
        da_gap = self._accel(obs, dt_s, reading.gap_m + c.gap_noise_m, reading.leader_speed_mps) - a
        da_speed = self._accel(obs, dt_s, reading.gap_m, reading.leader_speed_mps + c.speed_noise_mps) - a
        return a, (da_gap**2 + da_speed**2) ** 0.5

    def update(self, obs: Observation) -> bool:
        c = self.config
        v = obs.truth.speed_mps
        if self._last_time_s is not None and obs.time_s > self._last_time_s:
            dt = obs.time_s - self._last_time_s
            if self._predicted_mps2 is not None:
                predicted, sigma = self._predicted_mps2
                r = (v - self._last_speed_mps) / dt - predicted
                k = c.drift_mps2 + c.noise_sigmas * sigma
                cap = c.cap_factor * c.threshold_mps2
                self.high = min(cap, max(0.0, self.high + r - k))
                self.low = min(cap, max(0.0, self.low - r - k))
            self._predicted_mps2 = self.predict(obs, dt)
        self._last_time_s, self._last_speed_mps = obs.time_s, v
        on = max(self.high, self.low) > c.threshold_mps2
        self.reason = ("accelerates more than predicted" if self.high >= self.low else "brakes more than predicted") if on else ""
        return on
