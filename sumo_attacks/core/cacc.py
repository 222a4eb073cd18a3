"""SUMO's CACC (and ACC) car-following law as pure functions: V2V inputs in, next speed out.

The law of SUMO's `carFollowModel="CACC"` (MSCFModel_CACC, after Milanes & Shladover 2015 and
Xiao, Wang & van Arem 2017) and of the `ACC` model it falls back to behind a non-CACC leader
(MSCFModel_ACC), written out so an attack can corrupt its inputs (leader speed, gap, and the
leader acceleration of an optional feed-forward term). Gains and thresholds are SUMO's defaults,
named after its vType attributes. tests/test_cacc.py checks the law against hand-computed values
and against SUMO's own CACC trajectories (docs/cacc.md states the tolerance).

Conventions, as SUMO 1.28's: `gap2pred_m` is the bumper-to-bumper gap minus the follower's
minGap (what `getLeader` returns), and the desired gap is h v on top of it (older SUMO releases
subtracted minGap a second time and added h a in de/dt; 1.28 does neither, measured in
tests/test_cacc_sumo.py). The gains are per reference step
of 0.1 s: the law proposes a speed change for 0.1 s and SUMO rescales it to its step length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

REFERENCE_STEP_S = 0.1  # [s] the step the CACC gains were tuned for (SUMO rescales the change)
EMERGENCY_OVERRIDE_MPS = 2.0  # [m/s] SUMO overrides the CACC speed when it exceeds the safe speed by this much
SPEED_CONTROL_TIME_GAP_S = 2.0  # [s] above this time gap to the leader: speed control (CACC)
GAP_CONTROL_TIME_GAP_S = 1.5  # [s] below this time gap: gap control (CACC); in between the previous law
ACC_SPEED_CONTROL_GAP_M = 120.0  # [m] above this gap: speed control (ACC)
ACC_GAP_CONTROL_GAP_M = 100.0  # [m] below this gap: gap control (ACC); in between the previous law
SPEED_CONTROL, GAP_CONTROL = 0, 1  # the control law a vehicle keeps between the thresholds


@dataclass(frozen=True)
class AccGains:
    """SUMO's ACC model (its vType attributes in brackets); accelerations in m/s^2."""

    headway_s: float = 1.0  # [s] desired time gap (tau)
    speed_control_gain: float = -0.4  # [1/s] speedControlGain
    gap_closing_gain_speed: float = 0.8  # [1/s] gapClosingControlGainSpeed
    gap_closing_gain_space: float = 0.04  # [1/s^2] gapClosingControlGainSpace
    gap_control_gain_speed: float = 0.07  # [1/s] gapControlGainSpeed
    gap_control_gain_space: float = 0.23  # [1/s^2] gapControlGainSpace
    collision_avoidance_gain_speed: float = 0.23  # [1/s] collisionAvoidanceGainSpeed
    collision_avoidance_gain_space: float = 0.8  # [1/s^2] collisionAvoidanceGainSpace


@dataclass(frozen=True)
class CaccParams:
    """SUMO's CACC model with its defaults (vType attribute names in brackets)."""

    headway_s: float = 1.0  # [s] desired time gap to a CACC leader (tau)
    min_gap_m: float = 2.5  # [m] minGap
    accel_mps2: float = 2.6  # [m/s^2] accel: the most the speed can rise per second
    emergency_decel_mps2: float = 9.0  # [m/s^2] emergencyDecel: the most it can fall
    decel_mps2: float = 4.5  # [m/s^2] decel, in the safe speed
    max_speed_mps: float = 55.55  # [m/s] maxSpeed
    speed_control_gain: float = -0.4  # [1/s] speedControlGainCACC
    gap_closing_gain_gap: float = 0.005  # [1/s per reference step] gapClosingControlGainGap
    gap_closing_gain_gap_dot: float = 0.05  # [-] gapClosingControlGainGapDot
    gap_control_gain_gap: float = 0.45  # [1/s per reference step] gapControlGainGap
    gap_control_gain_gap_dot: float = 0.0125  # [-] gapControlGainGapDot
    collision_avoidance_gain_gap: float = 0.45  # [1/s per reference step] collisionAvoidanceGainGap
    collision_avoidance_gain_gap_dot: float = 0.05  # [-] collisionAvoidanceGainGapDot
    headway_acc_s: float = 1.0  # [s] headwayTimeCACCToACC: the time gap behind a non-CACC leader
    # beyond SUMO: the leader's acceleration received over V2V, fed forward (0 = SUMO's law)
    leader_accel_feedforward: float = 0.0  # [-] share of the leader's acceleration added to the command

    @property
    def acc(self) -> AccGains:
        return AccGains(headway_s=self.headway_acc_s)


@dataclass(frozen=True)
class CaccInput:
    """What the CACC law reads at one instant (the V2V-received ones may be corrupted)."""

    speed_mps: float  # own speed (on-board)
    accel_mps2: float  # own acceleration over the last step (on-board)
    gap2pred_m: float  # gap to the leader minus minGap; math.inf without a leader
    leader_speed_mps: float  # V2V
    desired_speed_mps: float  # min(maxSpeed, lane speed x speedFactor)
    leader_is_cacc: bool = True
    leader_accel_mps2: float = 0.0  # V2V; used only with leader_accel_feedforward > 0


@dataclass(frozen=True)
class Command:
    speed_mps: float  # the next speed, within accel / emergency decel of the current one
    mode: str  # SUMO's caccVehicleMode names: CC, ACC, CACC_GAP_CL, CACC_GAP, CACC_CA
    control: int  # SPEED_CONTROL or GAP_CONTROL, to pass back in as `previous_control`


def cacc_proposal_mps(p: CaccParams, x: CaccInput, previous_control: int) -> tuple[float, str, int]:
    """SUMO's MSCFModel_CACC::_v: the speed proposed for the next 0.1 s (before rescaling)."""
    v, v_err = x.speed_mps, x.speed_mps - x.desired_speed_mps
    time_gap_s = x.gap2pred_m / v if v > 0 else math.inf
    if time_gap_s > SPEED_CONTROL_TIME_GAP_S:
        control = SPEED_CONTROL
    elif time_gap_s < GAP_CONTROL_TIME_GAP_S:
        control = GAP_CONTROL
    else:
        control = previous_control
    if control == SPEED_CONTROL or not math.isfinite(x.gap2pred_m):
        return v + p.speed_control_gain * v_err * REFERENCE_STEP_S, "CC", control
    if not x.leader_is_cacc:
        accel, _ = _acc_accel(p.acc, x.gap2pred_m, v, x.leader_speed_mps, v_err, GAP_CONTROL)
        # SUMO's ACC proposes v + a * its own step; the CACC wrapper rescales v + a * 0.1 the same way
        return v + accel * REFERENCE_STEP_S, "ACC", control
    spacing_err = x.gap2pred_m - p.headway_s * v  # e = s - h v
    spacing_err_dot = x.leader_speed_mps - v - p.headway_s * x.accel_mps2  # de/dt = v_l - v - h a
    if 0.0 < spacing_err < 0.2 and v_err < 0.1:
        k, kd, mode = p.gap_control_gain_gap, p.gap_control_gain_gap_dot, "CACC_GAP"
    elif spacing_err < 0.0:
        k, kd, mode = p.collision_avoidance_gain_gap, p.collision_avoidance_gain_gap_dot, "CACC_CA"
    else:
        k, kd, mode = p.gap_closing_gain_gap, p.gap_closing_gain_gap_dot, "CACC_GAP_CL"
    feedforward = p.leader_accel_feedforward * x.leader_accel_mps2 * REFERENCE_STEP_S
    return v + k * spacing_err + kd * spacing_err_dot + feedforward, mode, control


def cacc_command(p: CaccParams, x: CaccInput, dt_s: float, previous_control: int = SPEED_CONTROL) -> Command:
    """The next speed of a CACC vehicle, as SUMO's followSpeed and its speed limits give it.

    v_CACC = v + (v_prop - v) * dt / 0.1 (the 0.1 s proposal rescaled to the step); when the
    safe speed v_safe (SUMO's Euler one) is exceeded by more than min(2 m/s, gap), v_safe + that
    margin instead; then bounded to [v - emergencyDecel dt, min(v + accel dt, v_des)] and >= 0.
    """
    proposal, mode, control = cacc_proposal_mps(p, x, previous_control)
    v = x.speed_mps
    v_cacc = max(0.0, v + (proposal - v) * dt_s / REFERENCE_STEP_S)
    if math.isfinite(x.gap2pred_m):
        v_safe = safe_follow_speed_mps(x.gap2pred_m, v, x.leader_speed_mps, p.decel_mps2, p.decel_mps2, p.headway_s, dt_s)
        margin = min(EMERGENCY_OVERRIDE_MPS, x.gap2pred_m)
        if v_safe + margin < v_cacc:
            v_cacc = max(0.0, v_safe + margin)
    return Command(_bounded(p, v, v_cacc, x.desired_speed_mps, dt_s), mode, control)


def acc_command(p: CaccParams, x: CaccInput, dt_s: float, previous_control: int = SPEED_CONTROL,
                headway_s: float | None = None) -> Command:
    """SUMO's ACC law on the vehicle's own sensor (the fallback): a = f(gap, v_l - v, v - v_des).

    `headway_s` overrides the ACC time gap (headwayTimeCACCToACC by default).
    """
    gains = AccGains(headway_s=p.headway_acc_s if headway_s is None else headway_s)
    v, v_err = x.speed_mps, x.speed_mps - x.desired_speed_mps
    accel, control = _acc_accel(gains, x.gap2pred_m, v, x.leader_speed_mps, v_err, previous_control)
    v_acc = max(0.0, v + accel * dt_s)
    if math.isfinite(x.gap2pred_m):
        v_safe = safe_follow_speed_mps(x.gap2pred_m, v, x.leader_speed_mps, p.decel_mps2, p.decel_mps2, gains.headway_s, dt_s)
        if v_safe + EMERGENCY_OVERRIDE_MPS < v_acc:
            v_acc = v_safe + EMERGENCY_OVERRIDE_MPS
    return Command(_bounded(p, v, v_acc, x.desired_speed_mps, dt_s), "ACC", control)


def _acc_accel(g: AccGains, gap2pred_m: float, v: float, v_leader: float, v_err: float, previous_control: int) -> tuple[float, int]:
    """MSCFModel_ACC: speed control far away, gap control close, the previous law in between."""
    if gap2pred_m > ACC_SPEED_CONTROL_GAP_M:
        control = SPEED_CONTROL
    elif gap2pred_m < ACC_GAP_CONTROL_GAP_M:
        control = GAP_CONTROL
    else:
        control = previous_control
    if control == SPEED_CONTROL:
        return g.speed_control_gain * v_err, control
    spacing_err = gap2pred_m - g.headway_s * v
    dv = v_leader - v
    if abs(spacing_err) < 0.2 and abs(v_err) < 0.1:
        return g.gap_control_gain_speed * dv + g.gap_control_gain_space * spacing_err, control
    if spacing_err < 0.0:
        return g.collision_avoidance_gain_speed * dv + g.collision_avoidance_gain_space * spacing_err, control
    return g.gap_closing_gain_speed * dv + g.gap_closing_gain_space * spacing_err, control


def _bounded(p: CaccParams, v: float, v_next: float, desired_mps: float, dt_s: float) -> float:
    upper = min(v + p.accel_mps2 * dt_s, desired_mps, p.max_speed_mps)
    lower = max(0.0, v - p.emergency_decel_mps2 * dt_s)
    return max(lower, min(v_next, upper))


def brake_gap_m(speed_mps: float, decel_mps2: float, dt_s: float) -> float:
    """Distance to stop braking `decel` each Euler step (SUMO's brakeGap without headway)."""
    reduction = decel_mps2 * dt_s
    if reduction <= 0:
        return math.inf
    steps = int(speed_mps / reduction)
    return dt_s * (steps * speed_mps - reduction * steps * (steps + 1) / 2.0)


def safe_follow_speed_mps(gap2pred_m: float, speed_mps: float, leader_speed_mps: float, decel_mps2: float,
                          leader_decel_mps2: float, headway_s: float, dt_s: float) -> float:
    """SUMO's Euler maximumSafeFollowSpeed: the speed from which the vehicle, reacting after
    `headway_s` and braking `decel` each step, stops within the gap plus the leader's brake gap."""
    if gap2pred_m < 0:
        return max(0.0, speed_mps - 9.0 * dt_s)
    g = gap2pred_m + brake_gap_m(leader_speed_mps, max(decel_mps2, leader_decel_mps2), dt_s) - 1e-6
    if g <= 0:
        return 0.0
    b, t, s = decel_mps2 * dt_s, headway_s, dt_s
    n = math.floor(0.5 - (t + math.sqrt(s * s + 4.0 * (s * (2.0 * g / b - t) + t * t)) * -0.5) / s)
    h = 0.5 * n * (n - 1) * b * s + n * b * t
    return n * b + (g - h) / (n * s + t)
