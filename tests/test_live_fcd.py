"""The live FCD (sumo_attacks/run/live_fcd.py) without SUMO: SUMO's rounding, its decimals, and that
the live reduction equals the CSV file's (fcd_scan.scan) on the same rows, chunk boundaries included."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import numpy as np
import pytest

from sumo_attacks.core.schedule import Phase
from sumo_attacks.run.fcd_scan import scan
from sumo_attacks.run.live_fcd import LiveFcd, fcd_digits, sumo_round
from sumo_attacks.sumo.connection import traci_constants


@pytest.mark.parametrize("step, digits", [(0.033, 3), (0.001, 3), (0.125, 3), (0.1, 2), (0.05, 2), (0.5, 2), (1.0, 2)])
def test_fcd_digits_follow_sumo(step, digits):
    assert fcd_digits(step) == digits


def test_fcd_digits_keep_a_higher_precision():
    assert fcd_digits(0.1, precision=4) == 4
    assert fcd_digits(0.033, precision=5) == 5


def test_sumo_round_is_printf_rounding_even_next_to_ties():
    # values where rint(x * 10**d) / 10**d rounds the wrong way (the product lands on a tie)
    near_ties = [0.005, 0.015, 0.025, 0.0005, 0.0025, 0.0055]
    rng = random.Random(7)
    values = near_ties + [math.nextafter(x, 1.0) for x in near_ties] + [-x for x in near_ties]
    values += [1.0625, 0.125, 2.675, -2.675, 0.0, -0.0, 1e-9, 123456.7895]
    values += [rng.uniform(-50.0, 50.0) for _ in range(2000)]
    x = np.array(values)
    for d in (2, 3):
        want = np.array([float(f"{v:.{d}f}") for v in values])
        assert np.array_equal(sumo_round(x, d), want), d
    naive = np.rint(np.array(near_ties[:3]) * 100.0) / 100.0
    assert not np.array_equal(naive, [float(f"{v:.2f}") for v in near_ties[:3]])  # the case is real


@dataclass
class _Step:
    time_s: float
    vehicles: list  # (id, type, speed, accel, leader id, gap as getLeader gives it, fuel, electricity)


class _FakeSession:
    """What Fleet reads of a session, from scripted steps: ids join and leave, the results are subscription dicts."""

    def __init__(self, steps, dt, min_gap):
        self.steps, self.step_length_s, self.min_gap = steps, dt, min_gap
        self.k = -1
        self.kept: set[str] = set()

    def advance(self):
        self.k += 1

    @property
    def time_s(self):
        return self.steps[self.k].time_s

    def _ids(self, k):
        return {v[0] for v in self.steps[k].vehicles} if 0 <= k < len(self.steps) else set()

    def vehicle_ids(self):
        return tuple(sorted(self._ids(self.k)))

    def departed_ids(self):
        return tuple(sorted(self._ids(self.k) - self._ids(self.k - 1)))

    def arrived_ids(self):
        return tuple(sorted(self._ids(self.k - 1) - self._ids(self.k)))

    def keep_subscribed(self, vid, variables, lookahead_m):
        self.kept.add(vid)

    def let_go(self, vid):
        self.kept.discard(vid)

    def vehicle_type(self, vid):
        return next(v[1] for v in self.steps[self.k].vehicles if v[0] == vid)

    def min_gap_m(self, vid):
        return self.min_gap

    def kept_values(self, pick):
        tc = traci_constants()
        ids, values = [], []
        for vid, vtype, speed, accel, leader, gap, fuel, el in sorted(self.steps[self.k].vehicles):
            if vid in self.kept:
                ids.append(vid)
                values.append(pick({tc.VAR_SPEED: speed, tc.VAR_ACCELERATION: accel, tc.VAR_LEADER: (leader, gap),
                                    tc.VAR_FUELCONSUMPTION: fuel, tc.VAR_ELECTRICITYCONSUMPTION: el}))
        return tuple(ids), values


def _scripted(seed=3, steps=60, dt=0.033):
    rng = random.Random(seed)
    out = []
    for k in range(1, steps + 1):
        t = round(k * dt, 3)  # TraCI's time after the step
        present = [f"v{i}" for i in range(12) if i * 3 <= k < i * 3 + 40]  # vehicles join and leave
        vehicles = []
        for i, vid in enumerate(present):
            leader = present[i - 1] if i else ""
            vehicles.append((vid, "EV" if i % 2 else "ICE", rng.uniform(0, 30), rng.uniform(-6, 3), leader,
                             rng.uniform(0.5, 60) if leader else -1.0, 0.0 if i % 2 else rng.uniform(0, 3000),
                             rng.uniform(-5, 20) if i % 2 else 0.0))
        out.append(_Step(t, vehicles))
    return out


def _csv_of(steps, dt, min_gap, digits):
    """SUMO's CSV FCD of the scripted steps (the row SUMO labels with the step's start time)."""
    lines = ["timestep_time;vehicle_id;vehicle_type;vehicle_speed;vehicle_acceleration;vehicle_leaderID;"
             "vehicle_leaderGap;vehicle_fuel;vehicle_electricity"]
    for step in steps:
        label = (round(step.time_s * 1000) - round(dt * 1000)) / 1000
        for vid, vtype, speed, accel, leader, gap, fuel, el in sorted(step.vehicles):
            full_gap = gap + min_gap if leader else -1.0
            cells = [f"{label:.3f}", vid, vtype] + [f"{v:.{digits}f}" for v in (speed, accel)] + [leader, f"{full_gap:.{digits}f}"]
            cells += [f"{v:.{digits}f}" for v in (fuel, el)]
            lines.append(";".join(cells))
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("chunk_rows", [7, 1 << 16])
def test_live_reduction_equals_the_csv_files(tmp_path, chunk_rows):
    dt, min_gap = 0.033, 2.5
    steps = _scripted(dt=dt)
    phases = [Phase("pre", 0.0, 0.6), Phase("during", 0.6, 1.2), Phase("post", 1.2, 2.0)]
    session = _FakeSession(steps, dt, min_gap)
    live = LiveFcd(phases, lookahead_m=1000.0, energy=True, chunk_rows=chunk_rows)
    for _ in steps:
        session.advance()
        live.after_step(session)
    got = live.result()
    path = tmp_path / "fcd.csv"
    path.write_text(_csv_of(steps, dt, min_gap, fcd_digits(dt)), encoding="utf-8")
    want = scan(path, phases, step_length_s=dt, chunk_rows=chunk_rows, acceleration=True)
    assert live.samples == sum(len(s.vehicles) for s in steps)
    assert got.metrics() == want.metrics()  # PhaseMetrics equality: every number to the last bit
    assert got.metrics(["v1", "v4"], first_collision_s=1.0) == want.metrics(["v1", "v4"], first_collision_s=1.0)
    assert got.energy_records({"EV"}) == want.energy_records({"EV"})
    assert got.peak_decel_mps2(0.5) == want.peak_decel_mps2(0.5) > 0.0
    assert {p.vehicles for p in got.metrics()} != {0}


def test_live_rounds_like_the_file_not_at_full_precision(tmp_path):
    """The same run at full precision gives other metrics: the rounding is what makes them the file's."""
    dt, min_gap = 0.1, 2.5
    steps = _scripted(seed=5, dt=dt)
    phases = [Phase("all", 0.0, 10.0)]
    session = _FakeSession(steps, dt, min_gap)
    live = LiveFcd(phases, lookahead_m=1000.0, precision=12)  # as if SUMO printed twelve decimals
    for _ in steps:
        session.advance()
        live.after_step(session)
    path = tmp_path / "fcd.csv"
    path.write_text(_csv_of(steps, dt, min_gap, 2), encoding="utf-8")
    want = scan(path, phases)
    assert live.result().metrics()[0].v_avg_mps != want.metrics()[0].v_avg_mps
    assert math.isclose(live.result().metrics()[0].v_avg_mps, want.metrics()[0].v_avg_mps, abs_tol=0.005)


def test_a_fleet_that_never_braked_has_a_peak_deceleration_of_plus_zero():
    """severity.csv prints it: 0.000000, not -0.000000 (the minimum acceleration is 0.0, its negation -0.0)."""
    steps = [_Step(s.time_s, [v[:3] + (0.0,) + v[4:] for v in s.vehicles]) for s in _scripted(seed=9, steps=20)]
    session = _FakeSession(steps, 0.033, 2.5)
    live = LiveFcd([Phase("all", 0.0, 5.0)], lookahead_m=1000.0)
    for _ in steps:
        session.advance()
        live.after_step(session)
    peak = live.peak_decel_mps2(0.0)
    assert peak == 0.0 and math.copysign(1.0, peak) == 1.0


def test_leader_results_without_a_pair_count_as_no_leader():
    """SUMO's getLeader gives (id, gap), an empty id without a leader; anything that is not a pair
    (none seen in SUMO) takes the slow path and also counts as no leader, without failing the run."""
    from sumo_attacks.run.live_fcd import _leaders

    has, gap = _leaders([("a", 1.5), ("", -1.0), ("b", 0.0)])
    assert has.tolist() == [True, False, True] and gap.tolist() == [1.5, 0.0, 0.0]
    has, gap = _leaders([("a", 1.5), None, (), ("", -1.0), ("c", 2.25)])
    assert has.tolist() == [True, False, False, False, True] and gap.tolist() == [1.5, 0.0, 0.0, 0.0, 2.25]
