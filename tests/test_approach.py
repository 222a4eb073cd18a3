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
