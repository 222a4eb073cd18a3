"""The pure CACC/ACC law, the CACC V2V attacks and the fallback state machine, against hand-computed values (no SUMO)."""

from __future__ import annotations

import pytest

from sumo_attacks.attacks import build_attack
from sumo_attacks.core.cacc import GAP_CONTROL, SPEED_CONTROL, CaccInput, CaccParams, cacc_command, cacc_proposal_mps
from sumo_attacks.core.fallback import ACC, CACC, Fallback
from sumo_attacks.core.perception import History, Perception, VehicleState
from sumo_attacks.run.cacc_control import inconsistent

P = CaccParams()  # SUMO's defaults, headway 1 s


def test_gap_closing_mode():
    # e = 25 - 1 * 20 = 5; de/dt = 21 - 20 - 1 * 0.5 = 0.5; v + 0.005 * 5 + 0.05 * 0.5 = 20.05
    x = CaccInput(speed_mps=20.0, accel_mps2=0.5, gap2pred_m=25.0, leader_speed_mps=21.0, desired_speed_mps=30.0)
    c = cacc_command(P, x, 0.1, GAP_CONTROL)
    assert c.mode == "CACC_GAP_CL" and c.speed_mps == pytest.approx(20.05)


def test_collision_avoidance_mode_is_bounded_by_emergency_decel():
    # e = 18 - 20 = -2; v + 0.45 * -2 + 0.05 * (19 - 20) = 19.05, below v - 9 * 0.1 = 19.1
    x = CaccInput(20.0, 0.0, 18.0, 19.0, 30.0)
    assert cacc_proposal_mps(P, x, GAP_CONTROL)[0] == pytest.approx(19.05)
    c = cacc_command(P, x, 0.1, GAP_CONTROL)
    assert c.mode == "CACC_CA" and c.speed_mps == pytest.approx(19.1)


def test_gap_mode_rescaled_to_the_step():
    # e = 0.1 in (0, 0.2), v_err < 0.1: v + 0.45 * 0.1 = 20.045 per 0.1 s; at 0.05 s half of it
    x = CaccInput(20.0, 0.0, 20.1, 20.0, 25.0)
    c = cacc_command(P, x, 0.05, GAP_CONTROL)
    assert c.mode == "CACC_GAP" and c.speed_mps == pytest.approx(20.0225)


def test_speed_control_far_away_and_accel_bound():
    # time gap 5 s > 2 s: v - 0.4 (20 - 30) 0.1 = 20.4, above v + 2.6 * 0.1 = 20.26
    x = CaccInput(20.0, 0.0, 100.0, 20.0, 30.0)
    c = cacc_command(P, x, 0.1, GAP_CONTROL)
    assert c.mode == "CC" and c.control == SPEED_CONTROL and c.speed_mps == pytest.approx(20.26)


def test_time_gap_between_thresholds_keeps_the_previous_law():
    x = CaccInput(20.0, 0.0, 36.0, 20.0, 30.0)  # 1.8 s
    assert cacc_command(P, x, 0.1, SPEED_CONTROL).mode == "CC"
    assert cacc_command(P, x, 0.1, GAP_CONTROL).mode == "CACC_GAP_CL"


def test_leader_accel_feedforward():
    x = CaccInput(20.0, 0.5, 25.0, 21.0, 30.0, leader_accel_mps2=2.0)
    ff = CaccParams(leader_accel_feedforward=1.0)
    assert cacc_proposal_mps(ff, x, GAP_CONTROL)[0] == pytest.approx(20.05 + 2.0 * 0.1)
    assert cacc_proposal_mps(P, x, GAP_CONTROL)[0] == pytest.approx(20.05)  # SUMO's law ignores it


# ------------------------------------------------------------------------------------ attacks

def _timeline(n=11, dt=0.1, position=lambda t: 100.0 + 10.0 * t):
    """Own speed 10; gap 20 + t; leader speed 10 + 2 t (a_l = 2)."""
    h, ps = History(), []
    for k in range(n):
        t = round(k * dt, 3)
        p = Perception(t, (VehicleState("f", 10.0, 20.0 + t, 5.0), VehicleState("l", 10.0 + 2.0 * t, 50.0, 5.0)),
                       position_m=position(t))
        h.append(p)
        ps.append(p)
    return h, ps


@pytest.mark.parametrize("params, expected", [({"mode": "offset", "offset_mps2": 2.0}, 4.0),
                                              ({"mode": "scale", "factor": 3.0}, 6.0), ({"mode": "flip"}, -2.0)])
def test_accel_falsification(params, expected):
    h, ps = _timeline()
    got = build_attack("accel_falsification", params).perceive(ps[-1], h, ps[0])
    assert got.leader_accel_mps2 == pytest.approx(expected)
    assert got.gap_m == pytest.approx(21.0) and got.relative_speed_mps == pytest.approx(2.0)


def test_constant_message_delay():
    # at t = 1 the message of t = 0.5: v_l = 11, s = 20.5 - 5 samples x 10 m/s x 0.1 s = 15.5, a_l = 2
    h, ps = _timeline()
    got = build_attack("msg_delay", {"delay_s": 0.5}).perceive(ps[-1], h, ps[0])
    assert got.relative_speed_mps == pytest.approx(11.0 - 10.0)
    assert got.gap_m == pytest.approx(15.5) and got.leader_accel_mps2 == pytest.approx(2.0)


def test_random_delay_is_seeded_and_bounded():
    uniform = build_attack("msg_delay", {"delay_s": 0.2, "distribution": "uniform", "spread_s": 0.3, "seed": 4})
    draws = [uniform.delay_at("f", k * 0.1) for k in range(2000)]
    assert all(0.2 <= d <= 0.5 for d in draws) and draws == [uniform.delay_at("f", k * 0.1) for k in range(2000)]
    expo = build_attack("msg_delay", {"delay_s": 0.0, "distribution": "exponential", "spread_s": 0.3, "seed": 4})
    mean = sum(expo.delay_at("f", k * 0.1) for k in range(4000)) / 4000
    assert mean == pytest.approx(0.3, rel=0.08)


def test_total_packet_loss_holds_the_onset_message():
    # all lost since onset t = 0: v_l = 10, s = 20 - 10 samples x 1 m = 10
    h, ps = _timeline()
    got = build_attack("packet_loss", {"loss_probability": 1.0}).perceive(ps[-1], h, ps[0])
    assert got.relative_speed_mps == pytest.approx(0.0) and got.gap_m == pytest.approx(10.0)
    none_lost = build_attack("packet_loss", {"loss_probability": 0.0}).perceive(ps[-1], h, ps[0])
    assert none_lost.gap_m == pytest.approx(21.0)


def test_gilbert_elliott_alternates_and_bursts():
    alternating = build_attack("packet_loss", {"model": "gilbert-elliott", "p_good_to_bad": 1.0, "p_bad_to_good": 1.0})
    assert alternating.losses("f", [k * 0.1 for k in range(6)]) == [True, False, True, False, True, False]
    bursty = build_attack("packet_loss", {"model": "gilbert-elliott", "p_good_to_bad": 0.05, "p_bad_to_good": 0.2, "seed": 1})
    lost = bursty.losses("f", [k * 0.1 for k in range(20000)])
    bursts, run = [], 0
    for x in lost + [False]:
        if x:
            run += 1
        elif run:
            bursts.append(run)
            run = 0
    assert sum(bursts) / len(bursts) == pytest.approx(1 / 0.2, rel=0.15)  # mean bad sojourn 1 / p_bg
    assert sum(lost) / len(lost) == pytest.approx(0.05 / 0.25, rel=0.15)  # stationary share of bad


def test_bernoulli_loss_rate():
    lossy = build_attack("packet_loss", {"loss_probability": 0.3, "seed": 2})
    lost = lossy.losses("f", [k * 0.1 for k in range(20000)])
    assert sum(lost) / len(lost) == pytest.approx(0.3, abs=0.015)


def test_jamming_over_an_area():
    # positions 100 + 10 t: jammed in [103, 106] = t 0.3 .. 0.6
    h, ps = _timeline(n=8)
    jam = build_attack("jamming", {"start_m": 103.0, "end_m": 106.0})
    h6 = History()
    for p in ps[:7]:
        h6.append(p)
    at06 = jam.perceive(ps[6], h6, ps[0])  # last received t = 0.2: s = 20.2 - 4 x 1 m, v_l = 10.4
    assert at06.gap_m == pytest.approx(16.2) and at06.relative_speed_mps == pytest.approx(0.4)
    at07 = jam.perceive(ps[7], h, ps[0])  # out of the area again
    assert at07.gap_m == pytest.approx(20.7)


# ------------------------------------------------------------------------------------ fallback

def test_fallback_engages_and_disengages_on_a_hand_made_alarm_stream():
    fb = Fallback(clear_s=1.0)
    alarms = [False, False, True, True, False, False, True, False, False, False, False]
    modes = [fb.update(0.5 * k, a) for k, a in enumerate(alarms)]
    assert modes == [CACC, CACC, ACC, ACC, ACC, ACC, ACC, ACC, ACC, CACC, CACC]
    assert fb.switches == [(1.0, ACC), (4.5, CACC)]


def test_consistency_check_against_the_sensor():
    h, ps = _timeline()
    delayed = build_attack("msg_delay", {"delay_s": 0.5}).perceive(ps[-1], h, ps[0])
    assert inconsistent(ps[-1], delayed, 1.0, 2.0)  # gap 15.5 vs 21
    truth = build_attack("truth").perceive(ps[-1], h, ps[0])
    assert not inconsistent(ps[-1], truth, 1.0, 2.0)
