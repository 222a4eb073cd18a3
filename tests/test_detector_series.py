"""The vectorised detectors (`Detector.series`) against their per-step monitors on hand-made streams:
the alarm state and its reason after every observation must be the same, sample for sample."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sumo_attacks.attacks import build_attack
from sumo_attacks.core.idm import IdmParams, clamp, idm_acceleration_mps2
from sumo_attacks.core.perception import History, Perceived, Perception, VehicleState
from sumo_attacks.detectors import Observation, build_detector
from sumo_attacks.detectors.base import series_by_monitor
from sumo_attacks.detectors.stream import ObservationStream

EV = IdmParams(accel_mps2=2.01, decel_mps2=8.97, delta=4.02, min_gap_m=2.02, tau_s=1.63, desired_speed_mps=33.34)
DT = 0.033
DETECTORS = ("consistency", "plausibility", "residual")


def follow(duration_s=40.0, attack=None, onset_s=10.0, end_s=math.inf, vid="6", variant=0, leader_gone=()):
    """A follower on its IDM behind an oscillating leader (closed loop through `attack` in its
    window); during `leader_gone` (start, end) SUMO sees no leader (gap inf)."""
    v, gap, vl = 10.0, 25.0, 12.0
    history = History(attack.history_s if attack else 0.0)
    onset = None
    out = []
    for k in range(1, int(duration_s / DT)):
        t = round(k * DT, 3)
        gone = any(a <= t < b for a, b in leader_gone)
        chain = (VehicleState(vid, v, math.inf, 5.0),) if gone else (VehicleState(vid, v, gap, 5.0), VehicleState("5", vl, 30.0, 5.0))
        truth = Perception(t, chain)
        history.append(truth)
        rx = Perceived.truth(truth)
        if attack is not None and onset_s <= t < end_s:
            onset = onset or truth
            rx = attack.perceive(truth, history, onset)
        out.append(Observation(t, vid, truth, rx, EV))
        a = clamp(idm_acceleration_mps2(EV, rx.speed_mps, rx.gap_m, rx.relative_speed_mps), -9.0, EV.accel_mps2)
        v = max(0.0, v + a * DT)
        vl = max(0.0, 12.0 + (3.0 + variant) * math.sin((0.25 + 0.05 * variant) * (t + DT) + variant))
        gap += (vl - v) * DT
    return out


def scripted(values, times=None, vid="3"):
    """A stream from explicit (gap, leader speed, own speed) triples, received = truth except where
    a 4th/5th/6th value gives the received gap / leader speed / own speed."""
    out = []
    for k, row in enumerate(values):
        t = times[k] if times is not None else round((k + 1) * DT, 3)
        gap, vl, v = row[:3]
        chain = (VehicleState(vid, v, gap, 5.0), VehicleState("2", vl, 30.0, 5.0))
        rgap = row[3] if len(row) > 3 else gap
        rvl = row[4] if len(row) > 4 else vl
        rv = row[5] if len(row) > 5 else v
        out.append(Observation(t, vid, Perception(t, chain), Perceived(rv, rgap, rvl - rv), EV))
    return out


STREAMS = {
    "clean": lambda: follow(),
    "clean-variant": lambda: follow(variant=2, vid="9"),
    "gap-offset": lambda: follow(attack=build_attack("offset", {"gap_offset_m": 8.0}), end_s=25.0),
    "dpda": lambda: follow(attack=build_attack("dpda", {"delay_s": 3.0})),
    "constant": lambda: follow(attack=build_attack("constant", {})),
    "eventual-stop": lambda: follow(attack=build_attack("eventual_stop", {})),
    "random": lambda: follow(attack=build_attack("random", {}), end_s=30.0),
    "leader-gone": lambda: follow(attack=build_attack("dpda", {"delay_s": 2.0}), leader_gone=[(5.0, 7.0), (20.0, 21.0)]),
    "implausible": lambda: scripted([(30.0, 12.0, 11.0), (5.0, 12.0, 11.0), (-1.0, 80.0, 11.0), (math.inf, 12.0, 11.0),
                                     (4.0, 12.0, 11.0), (4.0, 12.0, 11.0), (200.0, 12.0, 11.0), (20.0, -3.0, -1.0),
                                     (20.0, 12.0, 11.0, math.inf), (20.0, 12.0, 11.0, 25.0, 40.0, 0.0)] * 8),
    "implausible-sparse": lambda: scripted([(30.0, 12.0, 11.0), (5.0, 12.0, 11.0), (-1.0, 80.0, 11.0), (math.inf, 12.0, 11.0),
                                            (4.0, 12.0, 11.0), (200.0, 12.0, 11.0), (20.0, -3.0, -1.0), (math.inf, 12.0, 11.0),
                                            (4.0, 12.0, 11.0), (25.0, 40.0, 0.0)] * 4, times=[1.5 * (k + 1) for k in range(40)]),
    # received data held (dv = 1 m/s: only the freshness check fails), changing, then held with dv ~ 0
    "held": lambda: scripted([(20.0 - 0.033 * k, 13.0, 12.0, 20.0, 13.0, 12.0) for k in range(40)]
                             + [(18.7 + 0.01 * k, 12.0 + 0.01 * k, 12.0) for k in range(60)]
                             + [(19.3, 12.0, 12.0, 19.3, 12.05, 12.0)] * 40),
    "stopped": lambda: scripted([(3.0, 0.0, 0.0)] * 30 + [(3.0 + 0.01 * k, 0.3 * k, 0.1 * k) for k in range(30)]),
    "times-not-increasing": lambda: scripted([(30.0, 12.0, 11.0), (30.2, 12.5, 11.0), (30.3, 13.0, 11.5), (30.0, 12.0, 11.0)] * 5,
                                             times=[0.033, 0.066, 0.066, 0.05] * 5),
}


@pytest.mark.parametrize("stream", sorted(STREAMS))
@pytest.mark.parametrize("name", DETECTORS)
def test_series_equals_the_per_step_monitor(name, stream):
    observations = STREAMS[stream]()
    detector = build_detector(name)
    arrays = ObservationStream.from_observations(observations)
    got = detector.series(arrays)
    want = series_by_monitor(detector, arrays)
    # the reference also straight from the original observations, not through the arrays
    mon = detector.monitor(observations[0].vehicle_id)
    direct = [mon.update(o) for o in observations]
    assert want.on.tolist() == direct
    assert got.on.tolist() == want.on.tolist()
    assert got.reasons == want.reasons
    assert got.episodes(arrays.time_s) == want.episodes(arrays.time_s)


def test_the_streams_exercise_every_detector():
    """The comparison means something only if the alarms go on and off in these streams."""
    for name in DETECTORS:
        detector = build_detector(name)
        fired = [s for s in STREAMS if detector.series(ObservationStream.from_observations(STREAMS[s]())).on.any()]
        assert len(fired) >= 3, (name, fired)
        assert not detector.series(ObservationStream.from_observations(STREAMS["clean"]())).on.any()


@pytest.mark.parametrize("name", DETECTORS)
def test_series_with_other_parameters(name):
    params = {"consistency": {"gap_threshold_m": 1.0, "trigger_samples": 1, "clear_samples": 3, "seed": 4},
              "plausibility": {"hold_s": 0.1, "max_age_s": 0.1, "position_tolerance_m": 0.05},
              "residual": {"threshold_mps2": 0.5, "drift_mps2": 0.05, "seed": 7}}[name]
    detector = build_detector(name, params)
    arrays = ObservationStream.from_observations(follow(attack=build_attack("dpda", {"delay_s": 1.0}), variant=1))
    got, want = detector.series(arrays), series_by_monitor(detector, arrays)
    assert want.on.any() and not want.on.all()
    assert got.on.tolist() == want.on.tolist() and got.reasons == want.reasons


def test_residual_without_idm_parameters_never_fires():
    observations = [Observation(o.time_s, o.vehicle_id, o.truth, o.received, None) for o in STREAMS["gap-offset"]()]
    got = build_detector("residual").series(ObservationStream.from_observations(observations))
    assert not got.on.any()


def test_sensor_read_many_equals_read():
    from sumo_attacks.detectors.sensor import OnboardSensor

    sensor = OnboardSensor(seed=3)
    for name in ("leader-gone", "stopped", "implausible"):
        observations = STREAMS[name]()
        s = ObservationStream.from_observations(observations)
        own, gap, leader, seen = sensor.read_many(s.vehicle_id, s.time_s, s.speed_mps, s.gap_m, s.leader_speed_mps)
        for k, o in enumerate(observations):
            r = sensor.read(o.truth)
            assert own[k] == r.speed_mps
            assert seen[k] == (r.gap_m is not None)
            if r.gap_m is not None:
                assert (gap[k], leader[k]) == (r.gap_m, r.leader_speed_mps)
        if name != "stopped":
            assert not seen.all() and seen.any()
        assert np.isnan(gap[~seen]).all()


def free_road_with_offset(offset_mps2=0.03, samples=300):
    """No leader in sight; the vehicle accelerates `offset_mps2` more than its IDM predicts."""
    v, rows = 5.0, []
    for _ in range(samples):
        rows.append((math.inf, v, v))
        v += (idm_acceleration_mps2(EV, v, math.inf, 0.0) + offset_mps2) * DT
    return scripted(rows)


def test_residual_free_road_allowance():
    """Out of sensor range the prediction has no spread: only the drift is allowed."""
    detector = build_detector("residual", {"threshold_mps2": 0.5, "drift_mps2": 0.0, "noise_sigmas": 5.0})
    arrays = ObservationStream.from_observations(free_road_with_offset())
    got, want = detector.series(arrays), series_by_monitor(detector, arrays)
    assert want.on.any() and not want.on.all()
    assert got.on.tolist() == want.on.tolist() and got.reasons == want.reasons


def test_residual_sensitive_parameters_on_a_vanishing_leader():
    """Small sums and an allowance that is all sensor spread: where the leader is out of sight the
    spread is 0, which these settings make visible."""
    detector = build_detector("residual", {"threshold_mps2": 0.02, "drift_mps2": 0.0, "noise_sigmas": 5.0})
    arrays = ObservationStream.from_observations(STREAMS["leader-gone"]())
    got, want = detector.series(arrays), series_by_monitor(detector, arrays)
    assert want.on.any() and not want.on.all()
    assert got.on.tolist() == want.on.tolist() and got.reasons == want.reasons


class _Session:
    """What DetectionObserver.after_step reads: the time and each watched vehicle's perception."""

    def __init__(self, streams):
        self.streams = streams  # vid -> observations, one per step (None: not in the simulation)
        self.k = 0

    @property
    def time_s(self):
        return round((self.k + 1) * DT, 3)

    def perceive(self, vid, vehicles_ahead, lookahead_m):
        obs = self.streams[vid][self.k]
        return None if obs is None else obs.truth

    def leader_state(self, vid, lookahead_m):
        """SumoSession.leader_state: perceive(vid, 1) as numbers (tests/test_live_fcd_sumo.py checks the real one)."""
        truth = self.perceive(vid, 1, lookahead_m)
        if truth is None:
            return None
        own = truth.chain[0]
        return truth.time_s, own.speed_mps, own.gap_m, truth.chain[1].speed_mps if len(truth.chain) > 1 else own.speed_mps


def test_observer_deferred_and_online_give_the_same_rows():
    """The observer's deferred path (recorded rows, Detector.series at the end) against its online
    path (every monitor every step) on the same watched vehicles, one of them without a leader for
    a while and one gone for a few steps."""
    from sumo_attacks.run.detection import DetectionObserver

    clean = follow(duration_s=30.0, vid="2")
    gone = follow(duration_s=30.0, vid="4", leader_gone=[(3.0, 6.0)])
    hidden = [None if 100 <= k < 130 else o for k, o in enumerate(follow(duration_s=30.0, vid="7", variant=3))]
    streams = {"2": clean, "4": gone, "7": hidden}
    observers = []
    for online in (frozenset(), frozenset(DETECTORS)):
        obs = DetectionObserver(detectors=[build_detector(n, {"clear_samples": 5} if n == "consistency" else None) for n in DETECTORS],
                                watched=list(streams), idm_for=lambda v: EV, attacked=("4",), onset_s=3.0, end_s=20.0,
                                online=online)
        session = _Session(streams)
        for session.k in range(len(clean)):
            obs.after_step(session)
        observers.append(obs)
    deferred, online = (o.rows(first_collision_s=25.0) for o in observers)
    assert len(deferred) == 9
    assert same_rows(deferred, online)
    assert any(r["alarms"] for r in deferred)


def same_rows(a, b):
    def norm(rows):
        return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()} for r in rows]

    return norm(a) == norm(b)
