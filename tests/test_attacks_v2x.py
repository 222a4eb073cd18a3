"""The V2X falsification attacks (constant, offset, random, eventual_stop, replay, dos, intermittent), without SUMO."""

from __future__ import annotations

import math

import pytest

from sumo_attacks.attacks import build_attack, registered
from sumo_attacks.attacks._v2x import own_travel_m, standard_normal, unit_uniform
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.perception import History, Perceived, Perception, VehicleState

V2X = ("constant", "offset", "random", "eventual_stop", "replay", "dos", "intermittent")
DT = 0.1


def state(t: float, v: float = 10.0, gap: float = 25.0, vl: float = 12.0, vid: str = "3") -> Perception:
    return Perception(t, (VehicleState(vid, v, gap, 5.0), VehicleState("2", vl, 30.0, 5.0), VehicleState("1", 11.0, 30.0, 5.0)))


def drive(attack, states):
    """Feed perceptions as the controller does (append, then perceive); onset = the first."""
    history = History(attack.history_s)
    out = []
    for p in states:
        history.append(p)
        out.append(attack.perceive(p, history, states[0]))
    return out


def test_all_v2x_attacks_registered():
    assert set(V2X) <= set(registered())


@pytest.mark.parametrize("name", V2X)
def test_clean_own_speed_and_finite(name):
    attack = build_attack(name)
    states = [state(round(k * DT, 3), v=10.0 + 0.1 * k) for k in range(30)]
    for p, out in zip(states, drive(attack, states)):
        assert out.speed_mps == p.speed_mps  # the own speed is on-board, never falsified
        assert math.isfinite(out.gap_m) and math.isfinite(out.relative_speed_mps)


def test_constant_position_speed_and_both():
    p = state(1.0)
    pos = build_attack("constant", {"falsify": "position", "gap_m": 40.0}).perceive(p, History(), p)
    assert (pos.gap_m, pos.relative_speed_mps) == (40.0, 2.0)
    spd = build_attack("constant", {"falsify": "speed", "leader_speed_mps": 3.0}).perceive(p, History(), p)
    assert (spd.gap_m, spd.relative_speed_mps) == (25.0, -7.0)
    both = build_attack("constant", {"falsify": "both", "gap_m": 40.0, "leader_speed_mps": 3.0}).perceive(p, History(), p)
    assert (both.gap_m, both.relative_speed_mps) == (40.0, -7.0)


def test_offset_adds_and_floors_speed():
    p = state(1.0)
    out = build_attack("offset", {"gap_offset_m": -5.0, "speed_offset_mps": 1.5}).perceive(p, History(), p)
    assert out.gap_m == 20.0 and out.relative_speed_mps == pytest.approx(3.5)
    floored = build_attack("offset", {"speed_offset_mps": -50.0}).perceive(p, History(), p)
    assert floored.relative_speed_mps == -10.0  # leader speed floored at 0


def test_random_is_deterministic_bounded_and_varies():
    a = build_attack("random", {"seed": 7})
    outs = [a.perceive(state(k * DT), History(), state(0.0)) for k in range(200)]
    again = [a.perceive(state(k * DT), History(), state(0.0)) for k in range(200)]
    assert outs == again
    gaps = [o.gap_m for o in outs]
    assert all(0.0 <= g <= 100.0 for g in gaps) and len(set(gaps)) > 190
    other_vehicle = a.perceive(state(1.0, vid="4"), History(), state(0.0))
    assert other_vehicle.gap_m != outs[10].gap_m
    other_seed = build_attack("random", {"seed": 8}).perceive(state(1.0), History(), state(0.0))
    assert other_seed.gap_m != outs[10].gap_m
    off = build_attack("random", {"mode": "offset", "falsify": "position", "gap_spread_m": 2.0})
    for k in range(50):
        o = off.perceive(state(k * DT), History(), state(0.0))
        assert 23.0 <= o.gap_m <= 27.0 and o.relative_speed_mps == 2.0


def test_uniform_mean_and_normal_moments():
    us = [unit_uniform(1, "v", k * 0.033, "x") for k in range(4000)]
    assert abs(sum(us) / len(us) - 0.5) < 0.02
    zs = [standard_normal(1, "v", k * 0.033, "n") for k in range(4000)]
    mean = sum(zs) / len(zs)
    var = sum((z - mean) ** 2 for z in zs) / len(zs)
    assert abs(mean) < 0.06 and abs(var - 1.0) < 0.08


def test_own_travel_sums_speed_times_step():
    h = History()
    for k in range(11):
        h.append(state(k * DT, v=float(k)))
    # samples after t=0.2: speeds 3..10, each 0.1 s
    assert own_travel_m(h, 0.2) == pytest.approx(sum(range(3, 11)) * DT)


def test_eventual_stop_reports_stopped_leader_at_onset_position():
    states = [state(round(k * DT, 3), v=10.0) for k in range(21)]
    outs = drive(build_attack("eventual_stop"), states)
    assert outs[0].gap_m == 25.0
    assert outs[-1].gap_m == pytest.approx(25.0 - 10.0 * 2.0)  # 2 s at 10 m/s closer to a stopped leader
    assert outs[-1].relative_speed_mps == -10.0


def test_eventual_stop_braking_profile():
    states = [state(round(k * DT, 3), v=10.0, vl=12.0) for k in range(31)]
    outs = drive(build_attack("eventual_stop", {"decel_mps2": 4.0}), states)
    # after 3 s: the fake leader stopped after 3 s of braking at 4 m/s^2 (12 / 4 = 3 s), 18 m travelled
    assert outs[-1].relative_speed_mps == pytest.approx(-10.0)
    assert outs[-1].gap_m == pytest.approx(25.0 + 18.0 - 30.0)
    assert outs[10].relative_speed_mps == pytest.approx(12.0 - 4.0 - 10.0)


def test_replay_uses_old_leader_position_with_current_own_position():
    states = [state(round(k * DT, 3), v=10.0, gap=20.0 + k, vl=5.0 + 0.1 * k) for k in range(40)]
    outs = drive(build_attack("replay", {"replay_s": 1.0}), states)
    # at k = 30 (t = 3.0): the message of t = 2.0 (k = 20): gap 40, leader speed 7; own travel 1 s * 10 m/s
    assert outs[30].gap_m == pytest.approx(40.0 - 10.0)
    assert outs[30].relative_speed_mps == pytest.approx(7.0 - 10.0)


def test_dos_holds_last_message_three_ways():
    states = [state(round(k * DT, 3), v=10.0, gap=25.0 - 0.1 * k, vl=12.0 - 0.1 * k) for k in range(21)]
    msg = drive(build_attack("dos"), states)[-1]
    assert msg.gap_m == pytest.approx(25.0 - 20.0) and msg.relative_speed_mps == pytest.approx(2.0)
    ext = drive(build_attack("dos", {"hold": "extrapolate"}), states)[-1]
    assert ext.gap_m == pytest.approx(25.0 + 12.0 * 2.0 - 20.0)
    inp = drive(build_attack("dos", {"hold": "input"}), states)[-1]
    assert inp.gap_m == 25.0 and inp.relative_speed_mps == pytest.approx(2.0)


def test_dos_partial_loss_passes_received_messages_through():
    attack = build_attack("dos", {"loss_probability": 0.5, "seed": 3})
    states = [state(round(k * DT, 3), v=10.0, gap=25.0 - 0.1 * k) for k in range(60)]
    outs = drive(attack, states)
    received = [k for k in range(1, 60) if not attack.lost("3", states[k].time_s)]
    assert 15 < len(received) < 45
    for k in received:
        assert outs[k] == Perceived.truth(states[k])
    held = next(k for k in range(1, 60) if attack.lost("3", states[k].time_s))
    assert outs[held] != Perceived.truth(states[held])


def test_dos_rejects_probability_above_one():
    with pytest.raises(ConfigError):
        build_attack("dos", {"loss_probability": 1.5})


def test_intermittent_switches_inner_attack_on_and_off():
    attack = build_attack("intermittent", {"inner": "offset", "inner_params": "gap_offset_m=7.5", "on_s": 1.0, "off_s": 2.0})
    states = [state(round(k * DT, 3)) for k in range(70)]
    outs = drive(attack, states)
    on = [k for k in range(70) if outs[k].gap_m == 32.5]
    assert on == list(range(0, 10)) + list(range(30, 40)) + list(range(60, 70))
    assert all(outs[k] == Perceived.truth(states[k]) for k in range(70) if k not in on)


def test_intermittent_gives_each_burst_its_own_onset():
    attack = build_attack("intermittent", {"inner": "eventual_stop", "on_s": 1.0, "off_s": 1.0})
    states = [state(round(k * DT, 3), v=10.0) for k in range(30)]
    outs = drive(attack, states)
    assert outs[9].gap_m == pytest.approx(25.0 - 9 * 1.0)  # 0.9 s into the first burst
    assert outs[25].gap_m == pytest.approx(25.0 - 5 * 1.0)  # 0.5 s into the second burst (onset t = 2.0)


def test_intermittent_rejects_bad_inner():
    with pytest.raises(ConfigError):
        build_attack("intermittent", {"inner": "nope"})
    with pytest.raises(ConfigError):
        build_attack("intermittent", {"inner": "ba", "inner_params": "hidden=x"})
    with pytest.raises(ConfigError):
        build_attack("intermittent", {"inner": "intermittent"})
    with pytest.raises(ConfigError):
        build_attack("intermittent", {"inner": "ba", "inner_params": "nonsense"})
    assert build_attack("intermittent", {"inner": "ba", "inner_params": "hidden=3"}).vehicles_ahead == 4
