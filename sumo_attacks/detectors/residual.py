"""`residual`: model-based residual, observed vs IDM-predicted acceleration, with a two-sided CUSUM."""

from __future__ import annotations

from dataclasses import dataclass

from sumo_attacks.attacks.base import param
from sumo_attacks.detectors.base import Detector, Observation, register
from sumo_attacks.detectors.sensor import OnboardSensor
from sumo_attacks.core.idm import clamp, idm_acceleration_mps2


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
        sensor = OnboardSensor(self.gap_noise_m, self.speed_noise_mps, 0.0, self.range_m, self.seed)
        return _ResidualMonitor(self, sensor)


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
