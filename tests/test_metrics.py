"""The paper's metrics on synthetic trajectories with hand-computed values; no SUMO."""

from __future__ import annotations

import math
import random
import statistics

import pytest

from sumo_attacks.run.scenario import Phase
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.sumo.fcd import iter_fcd, read_collisions
from sumo_attacks.run.metrics import MIN_SPEED_FOR_THW_MPS, PhaseAccumulator, metrics_from_fcd

ONE = (Phase("all", 0.0, 10.0),)


def _feed(samples, phases=ONE, vehicles=None, first_collision_s=None):
    acc = PhaseAccumulator(phases, vehicles)
    for s in samples:
        acc.add(*s)
    return acc.result(first_collision_s)


def test_known_mean_and_population_std():
    # vehicle a: speeds 1, 2, 3, 4 -> mean 2.5, population std sqrt(1.25); gaps 10, 10, 14, 14 -> std 2
    # vehicle b: speeds 5, 5, 5, 5 -> std 0; gaps 20, 22, 20, 22 -> std 1
    a = [(t, "a", v, g) for t, v, g in zip(range(4), (1.0, 2.0, 3.0, 4.0), (10.0, 10.0, 14.0, 14.0))]
    b = [(t, "b", 5.0, g) for t, g in zip(range(4), (20.0, 22.0, 20.0, 22.0))]
    (m,) = _feed(a + b)
    assert m.v_avg_mps == pytest.approx((2.5 + 5.0) / 2)
    assert m.vsd_mean_mps == pytest.approx((math.sqrt(1.25) + 0.0) / 2)
    assert m.ssd_mean_m == pytest.approx((2.0 + 1.0) / 2)
    thw_a = statistics.mean(g / v for v, g in zip((1.0, 2.0, 3.0, 4.0), (10.0, 10.0, 14.0, 14.0)))
    thw_b = statistics.mean(g / 5.0 for g in (20.0, 22.0, 20.0, 22.0))
    assert m.thw_mean_s == pytest.approx((thw_a + thw_b) / 2)
    assert m.vehicles == 2 and m.valid


def test_std_is_population_not_sample():
    speeds = [3.0, 7.0]
    (m,) = _feed([(t, "a", v, 10.0) for t, v in enumerate(speeds)])
    assert m.vsd_mean_mps == pytest.approx(statistics.pstdev(speeds)) == pytest.approx(2.0)
    assert m.vsd_mean_mps != pytest.approx(statistics.stdev(speeds))


def test_welford_matches_two_pass_on_a_long_noisy_stream():
    rng = random.Random(3)
    speeds = [15.0 + rng.gauss(0.0, 0.3) for _ in range(3000)]
    (m,) = _feed([(i * 0.003, "a", v, 20.0) for i, v in enumerate(speeds)])
    assert m.vsd_mean_mps == pytest.approx(statistics.pstdev(speeds), rel=1e-9)
    assert m.v_avg_mps == pytest.approx(statistics.fmean(speeds), rel=1e-12)


def test_thw_skips_near_standstill_but_speed_and_gap_count():
    slow = MIN_SPEED_FOR_THW_MPS  # exactly the threshold: skipped (v <= 0.1)
    samples = [(0, "a", 0.0, 5.0), (1, "a", slow, 5.0), (2, "a", 2.0, 6.0), (3, "a", 4.0, 8.0)]
    (m,) = _feed(samples)
    assert m.thw_mean_s == pytest.approx((6.0 / 2.0 + 8.0 / 4.0) / 2)
    assert m.v_avg_mps == pytest.approx((0.0 + slow + 2.0 + 4.0) / 4)
    assert m.ssd_mean_m == pytest.approx(statistics.pstdev([5.0, 5.0, 6.0, 8.0]))


def test_sample_without_leader_counts_for_speed_only():
    (m,) = _feed([(0, "a", 2.0, None), (1, "a", 4.0, 10.0), (2, "a", 6.0, math.inf)])
    assert m.v_avg_mps == pytest.approx(4.0)
    assert m.ssd_mean_m == pytest.approx(0.0)
    assert m.thw_mean_s == pytest.approx(2.5)


def test_phases_are_half_open():
    phases = (Phase("pre", 0.0, 2.0), Phase("post", 2.0, 4.0))
    samples = [(t, "a", float(t), 10.0) for t in (0.0, 1.0, 2.0, 3.0, 4.0)]
    pre, post = _feed(samples, phases)
    assert pre.v_avg_mps == pytest.approx(0.5)  # t = 0, 1 ; t = 2 belongs to post
    assert post.v_avg_mps == pytest.approx(2.5)  # t = 2, 3 ; t = 4 (= end) is outside


def test_phase_with_no_samples_is_nan():
    (m,) = _feed([(50.0, "a", 3.0, 10.0)])
    assert math.isnan(m.v_avg_mps) and m.vehicles == 0


@pytest.mark.parametrize(
    ("first_collision_s", "valid"),
    [(None, (True, True, True)), (75.0, (True, False, False)), (90.0, (True, True, False)),
     (30.5, (False, False, False)), (120.0, (True, True, True))],
)
def test_phase_invalid_when_it_ends_after_the_first_collision(first_collision_s, valid):
    phases = (Phase("pre", 30.0, 60.0), Phase("during", 60.0, 90.0), Phase("post", 90.0, 120.0))
    result = _feed([(t, "a", 10.0, 20.0) for t in (40.0, 70.0, 100.0)], phases, first_collision_s=first_collision_s)
    assert tuple(m.valid for m in result) == valid
    assert all(m.v_avg_mps == pytest.approx(10.0) for m in result)  # values kept, flagged


def test_vehicle_order_does_not_matter():
    rng = random.Random(11)
    samples = [(t * 0.1, vid, rng.uniform(5, 15), rng.uniform(10, 30)) for t in range(100) for vid in "abcde"]
    shuffled = samples[:]
    rng.shuffle(shuffled)
    (m1,) = _feed(samples)
    (m2,) = _feed(shuffled)
    for name in ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s"):
        assert getattr(m1, name) == pytest.approx(getattr(m2, name), rel=1e-12)


def test_vehicle_filter():
    samples = [(0, "a", 2.0, 10.0), (0, "b", 8.0, 10.0)]
    (m,) = _feed(samples, vehicles=["b"])
    assert m.v_avg_mps == pytest.approx(8.0) and m.vehicles == 1


def test_streaming_fcd_parse_and_metrics(write_fcd):
    path = write_fcd([
        (0.0, [{"id": "1", "type": "EV-ACC", "speed": "2.00", "pos": "5.00", "lane": "e0_0", "leaderID": "2", "leaderGap": "10.00"},
               {"id": "2", "type": "HDV", "speed": "4.00", "pos": "20.00", "lane": "e0_0", "leaderID": "", "leaderGap": "-1.00"}]),
        (1.0, [{"id": "2", "type": "HDV", "speed": "6.00", "pos": "25.00", "lane": "e0_0", "leaderID": "1", "leaderGap": "12.00"},
               {"id": "1", "type": "EV-ACC", "speed": "4.00", "pos": "8.00", "lane": "e0_0", "leaderID": "2", "leaderGap": "14.00"}]),
        (2.0, []),
    ])
    samples = list(iter_fcd(path))
    assert [(s.time_s, s.vehicle_id) for s in samples] == [(0.0, "1"), (0.0, "2"), (1.0, "2"), (1.0, "1")]
    assert samples[1].gap_m is None  # leaderGap -1 with no leader
    assert samples[0].vehicle_type == "EV-ACC" and samples[0].pos_m == 5.0 and samples[0].lane == "e0_0"

    (m,) = metrics_from_fcd(path, (Phase("all", 0.0, 2.0),))
    assert m.v_avg_mps == pytest.approx((3.0 + 5.0) / 2)
    assert m.vsd_mean_mps == pytest.approx(1.0)
    assert m.ssd_mean_m == pytest.approx((2.0 + 0.0) / 2)
    assert m.thw_mean_s == pytest.approx(((10 / 2 + 14 / 4) / 2 + 12 / 6) / 2)
    (only1,) = metrics_from_fcd(path, (Phase("all", 0.0, 2.0),), vehicles=["1"], first_collision_s=1.5)
    assert only1.v_avg_mps == pytest.approx(3.0) and not only1.valid


def test_fcd_with_bad_number_names_file_and_field(write_fcd):
    path = write_fcd([(0.0, [{"id": "1", "speed": "fast"}])])
    with pytest.raises(ConfigError) as info:
        list(iter_fcd(path))
    assert info.value.source == str(path) and info.value.field == "vehicle.speed"


def test_fcd_not_xml(tmp_path):
    path = tmp_path / "fcd.xml"
    path.write_text("<fcd-export><timestep time='0'>", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        list(iter_fcd(path))
    assert "well-formed" in info.value.problem


def test_collisions_keep_first_report_per_pair(tmp_path):
    path = tmp_path / "collisions.xml"
    path.write_text(
        "<collisions>\n"
        '  <collision time="70.10" type="collision" lane="e0_0" pos="3" collider="6" victim="5"/>\n'
        '  <collision time="70.13" type="collision" lane="e0_0" pos="3" collider="6" victim="5"/>\n'
        '  <collision time="69.00" type="collision" lane="e1_0" pos="3" collider="1" victim="10"/>\n'
        '  <collision time="71.00" type="collision" lane="e1_0" pos="3" collider="5" victim="6"/>\n'
        "</collisions>\n",
        encoding="utf-8",
    )
    got = [(c.time_s, c.collider, c.victim) for c in read_collisions(path)]
    assert got == [(69.0, "1", "10"), (70.1, "6", "5"), (71.0, "5", "6")]
