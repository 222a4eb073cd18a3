"""The pure IDM law (sumo_attacks.core.idm) against hand-computed values; no SUMO."""

from __future__ import annotations

import math

import pytest

from sumo_attacks.core.idm import IdmParams, clamp, desired_gap_m, equilibrium_gap_m, idm_acceleration_mps2
from sumo_attacks.sumo.vehicle_types import paper_vehicle_types

TYPES = paper_vehicle_types()


@pytest.fixture(params=sorted(TYPES))
def params(request) -> IdmParams:
    return TYPES[request.param].idm


def test_paper_parameters_reach_the_law():
    ev = TYPES["EV-ACC"].idm
    assert (ev.accel_mps2, ev.decel_mps2, ev.delta, ev.min_gap_m, ev.tau_s, ev.desired_speed_mps) == (
        2.01, 8.97, 4.02, 2.02, 1.63, 33.34,
    )


@pytest.mark.parametrize("speed_mps", [0.5, 5.0, 12.0, 15.5, 20.0])
def test_equilibrium_gap_gives_zero_acceleration(params, speed_mps):
    gap = equilibrium_gap_m(params, speed_mps)
    assert math.isfinite(gap) and gap > params.min_gap_m
    assert idm_acceleration_mps2(params, speed_mps, gap, 0.0) == pytest.approx(0.0, abs=1e-9)
    # a little closer brakes, a little farther accelerates
    assert idm_acceleration_mps2(params, speed_mps, gap * 0.99, 0.0) < 0.0
    assert idm_acceleration_mps2(params, speed_mps, gap * 1.01, 0.0) > 0.0


def test_equilibrium_gap_hand_computed():
    p = IdmParams(accel_mps2=1.0, decel_mps2=2.0, delta=4.0, min_gap_m=2.0, tau_s=1.5, desired_speed_mps=20.0)
    # s* = 2 + 1.5 * 10 = 17; 1 - (10/20)^4 = 15/16 -> s_e = 17 / sqrt(15/16)
    assert equilibrium_gap_m(p, 10.0) == pytest.approx(17.0 / math.sqrt(15.0 / 16.0))
    assert equilibrium_gap_m(p, 20.0) == math.inf


@pytest.mark.parametrize("speed_mps", [0.0, 3.0, 10.0, 30.0])
def test_free_road_is_accel_times_one_minus_speed_ratio(params, speed_mps):
    expected = params.accel_mps2 * (1.0 - (speed_mps / params.desired_speed_mps) ** params.delta)
    assert idm_acceleration_mps2(params, speed_mps, math.inf, 0.0) == pytest.approx(expected)


def test_free_road_at_standstill_is_full_acceleration(params):
    assert idm_acceleration_mps2(params, 0.0, math.inf, 0.0) == pytest.approx(params.accel_mps2)


def test_closing_leader_raises_desired_gap_and_brakes_harder(params):
    v = 15.0
    closing = -3.0  # v_leader - v < 0: the leader is slower
    assert desired_gap_m(params, v, closing) > desired_gap_m(params, v, 0.0) > desired_gap_m(params, v, 3.0)
    gap = equilibrium_gap_m(params, v)
    assert idm_acceleration_mps2(params, v, gap, closing) < idm_acceleration_mps2(params, v, gap, 0.0)


def test_desired_gap_hand_computed():
    p = IdmParams(accel_mps2=1.0, decel_mps2=4.0, delta=4.0, min_gap_m=2.0, tau_s=1.0, desired_speed_mps=30.0)
    # 2 + 1 * 10 - 10 * (-2) / (2 * sqrt(4)) = 2 + 10 + 5
    assert desired_gap_m(p, 10.0, -2.0) == pytest.approx(17.0)
    # a fast-opening gap floors the dynamic term at zero (as SUMO's IDM does)
    assert desired_gap_m(p, 10.0, 100.0) == pytest.approx(2.0)


def test_overlap_stays_finite_and_brakes(params):
    a = idm_acceleration_mps2(params, 10.0, -0.5, 0.0)
    assert math.isfinite(a) and a < -params.decel_mps2


@pytest.mark.parametrize(
    ("value", "expected"), [(-20.0, -9.0), (-9.0, -9.0), (0.3, 0.3), (2.01, 2.01), (5.0, 2.01)]
)
def test_clamp(value, expected):
    assert clamp(value, -9.0, 2.01) == expected
