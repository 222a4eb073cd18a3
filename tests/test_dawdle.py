"""Krauss's dawdling, as the controller applies it to a commanded vehicle's own model (core/dawdle.py)."""

from __future__ import annotations

import pytest

from sumo_attacks.core.dawdle import dawdled_speed_mps

DT = 0.5


def test_krauss_takes_off_dt_sigma_accel_u_above_accel():
    # v_max 20 m/s >= accel 2.6: 20 - 0.5 * 0.5 * 2.6 * 0.4 = 19.74
    assert dawdled_speed_mps("Krauss", 20.0, 20.0, 0.5, 2.6, 4.5, DT, 0.4) == pytest.approx(19.74, abs=1e-12)


def test_krauss_scales_by_the_speed_below_accel_and_orig1_does_not():
    # v_max 2 m/s < accel 2.6: Krauss takes 0.5 * 0.5 * 2 * 0.8 = 0.4; KraussOrig1 0.5 * 0.5 * 2.6 * 0.8 = 0.52
    assert dawdled_speed_mps("Krauss", 2.0, 2.0, 0.5, 2.6, 4.5, DT, 0.8) == pytest.approx(1.6, abs=1e-12)
    assert dawdled_speed_mps("KraussPS", 2.0, 2.0, 0.5, 2.6, 4.5, DT, 0.8) == pytest.approx(1.6, abs=1e-12)
    assert dawdled_speed_mps("KraussOrig1", 2.0, 2.0, 0.5, 2.6, 4.5, DT, 0.8) == pytest.approx(1.48, abs=1e-12)


def test_never_below_braking_at_decel_nor_zero():
    # sigma 1, u ~ 1: 10 - 0.5 * 2.6 = 8.7, but braking from 12 m/s at 4.5 m/s^2 gives 9.75: floored there
    assert dawdled_speed_mps("Krauss", 12.0, 10.0, 1.0, 2.6, 4.5, DT, 0.999999) == pytest.approx(9.75)
    # a planned stop stays a stop, and dawdling never asks for a negative speed
    assert dawdled_speed_mps("Krauss", 0.3, 0.0, 1.0, 2.6, 4.5, DT, 0.9) == 0.0
    assert dawdled_speed_mps("KraussOrig1", 0.5, 0.4, 1.0, 2.6, 0.1, DT, 0.9) >= 0.0


@pytest.mark.parametrize("model", ["IDM", "ACC", "CACC", "EIDM"])
def test_models_that_do_not_dawdle_keep_the_plan(model):
    assert dawdled_speed_mps(model, 20.0, 20.0, 0.5, 2.6, 4.5, DT, 0.9) == 20.0


def test_sigma_zero_keeps_the_plan():
    assert dawdled_speed_mps("Krauss", 20.0, 20.0, 0.0, 2.6, 4.5, DT, 0.9) == 20.0
