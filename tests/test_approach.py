"""SUMO's approach speed to a slower lane ahead (core/approach.py), against hand-computed values."""

from sumo_attacks.core.approach import free_speed_mps


def test_within_one_step_of_the_slower_lane_the_target_speed_applies():
    assert free_speed_mps(10.0, 4.5, 4.0, 5.0, 1.0) == 5.0  # dist 4 m < target x dt = 5 m


def test_hand_computed_semi_implicit_euler_case():
    # v = 5, b = 4.5: y = ((sqrt(14.5^2 + 8*4.5*20) - 4.5)/2 - 5)/4.5 = 1.78, floor 1;
    # exact gap = 4.5 + 5 + 5 = 14.5 m; (20 - 14.5)/2 + 4.5 + 5 = 12.25 m/s
    assert abs(free_speed_mps(12.0, 4.5, 20.0, 5.0, 1.0) - 12.25) < 1e-12


def test_farther_means_faster_and_never_below_the_target():
    speeds = [free_speed_mps(0.0, 4.5, d, 6.0, 1.0) for d in (0.0, 10.0, 50.0, 100.0, 200.0)]
    assert speeds == sorted(speeds) and speeds[0] == 6.0 and speeds[-1] > 40


def test_idm_slower_than_the_limit_is_capped_only_within_the_secure_gap():
    from sumo_attacks.core.approach import idm_free_speed_mps

    # target 6.53, tau 1, accel 2.6, decel 4.5: secure gap 6.53 + 6.53^2 / (2 sqrt(11.7)) = 12.764 m
    args = (6.53, 14.0, 2.6, 4.5, 1.0, 4.0, 2, 0.5)
    assert idm_free_speed_mps(6.18, 12.70, *args) == 6.53
    assert idm_free_speed_mps(6.18, 12.80, *args) is None  # beyond it: its own free speed, no limit


def test_idm_faster_than_the_limit_brakes_as_for_a_standing_car_where_the_lane_begins():
    from sumo_attacks.core.approach import idm_free_speed_mps, idm_speed_mps

    # 14 m/s, 40 m before a 3.9 m/s lane: two half steps of a = 2.6 (1 - (v/14)^4 - (s*/gap)^2),
    # s* = v tau + v^2 / (2 sqrt(ab)), the gap shrinking by v dt/2 after each
    two = 2.0 * (2.6 * 4.5) ** 0.5
    v, gap = 14.0, 40.0
    for _ in range(2):
        s_star = v * 1.0 + v * v / two
        v = v + 2.6 * (1.0 - (v / 14.0) ** 4 - (s_star / gap) ** 2) * 0.25
        gap -= v * 0.25
    got = idm_free_speed_mps(14.0, 40.0, 3.9, 14.0, 2.6, 4.5, 1.0, 4.0, 2, 0.5)
    assert abs(got - v) < 1e-12 and 12.0 < got < 13.5
    assert got == idm_speed_mps(14.0, 40.0, 0.0, 14.0, 2.6, two, 1.0, 4.0, 2, 0.5)
    # within the secure gap for the limit (3.9 + 3.9^2 / 6.84 = 6.12 m): at most the limit
    assert idm_free_speed_mps(5.0, 5.0, 3.9, 14.0, 2.6, 4.5, 1.0, 4.0, 2, 0.5) <= 3.9
