"""Each attack's perception transform against hand-computed values, and the attack contract.

Pure: no SUMO. A leader chain is built by hand (chain[0] = the attacked vehicle, chain[z] = the
z-th vehicle ahead), so every expected number below can be checked with pencil and paper.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing

import pytest

from sumo_attacks.attacks import build_attack, parameters, register, registered
from sumo_attacks.attacks.base import Attack
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.perception import History, Perceived, Perception, VehicleState

STEP_S = 0.033  # the paper's 30 Hz step; SUMO keeps whole milliseconds


def chain_at(time_s: float, speeds, gaps, lengths=None) -> Perception:
    lengths = lengths or [5.0] * len(speeds)
    return Perception(
        time_s,
        tuple(VehicleState(f"v{z}", float(v), float(s), float(l)) for z, (v, s, l) in enumerate(zip(speeds, gaps, lengths))),
    )


def sumo_times(start_s: float, end_s: float) -> list[float]:
    """SUMO's clock with 0.033 s steps: k * 0.033 s, whole milliseconds."""
    k0, k1 = math.ceil(start_s / STEP_S), math.floor(end_s / STEP_S)
    return [round(k * STEP_S, 3) for k in range(k0, k1 + 1)]


def time_coded(time_s: float, depth: int = 5) -> Perception:
    """A chain whose every number encodes the time, so a lookup shows which sample it used."""
    speeds = [10.0 + z + 0.01 * time_s for z in range(depth)]
    gaps = [20.0 + 3 * z + time_s for z in range(depth)]
    return chain_at(time_s, speeds, gaps)


def history_between(start_s: float, end_s: float, horizon_s: float = math.inf) -> History:
    h = History(horizon_s)
    for t in sumo_times(start_s, end_s):
        h.append(time_coded(t))
    return h


# --------------------------------------------------------------------------- DPDA

def test_dpda_reads_gap_and_relative_speed_at_the_whole_second_floor_of_t_minus_m():
    history = history_between(40.0, 70.0)
    now = history.latest  # t = 69.993 s -> floor(69.993 - 6) = 63
    assert now.time_s == pytest.approx(69.993)
    out = build_attack("dpda", {"delay_s": 6.0}).perceive(now, history, now)
    # 63 s = 1909.09 steps: SUMO has samples at 62.997 s and 63.030 s; the one at or before 63 s is taken
    expected = time_coded(62.997)
    assert out.gap_m == pytest.approx(expected.gap_m)
    assert out.gap_m == pytest.approx(20.0 + 62.997)
    assert out.relative_speed_mps == pytest.approx(expected.leader_speed_mps - expected.speed_mps)
    assert out.speed_mps == now.speed_mps  # own speed stays current
    assert out.forced_speed_mps is None


def test_dpda_takes_the_sample_exactly_on_the_whole_second_when_there_is_one():
    # 33 s = 1000 steps of 0.033 s exactly
    history = history_between(20.0, 39.2)
    now = history.latest  # 39.171 s -> floor(33.171) = 33
    out = build_attack("dpda", {"delay_s": 6.0}).perceive(now, history, now)
    assert out.gap_m == pytest.approx(20.0 + 33.0)


def test_dpda_holds_the_same_message_for_a_whole_second_then_jumps():
    history = History()
    attack = build_attack("dpda", {"delay_s": 8.0})
    seen = []
    for t in sumo_times(50.0, 72.0):
        history.append(time_coded(t))
        if t >= 70.0:
            seen.append((t, attack.perceive(history.latest, history, history.latest).gap_m))
    for t, gap in seen:
        whole = math.floor(t - 8.0)
        sample = max(x for x in sumo_times(whole - 1, whole + 1) if x <= whole + 1e-9)
        assert gap == pytest.approx(20.0 + sample)
    assert len({round(g, 6) for _, g in seen}) == 2  # 62 s and 63 s: two messages in two seconds


def test_dpda_with_a_fractional_delay_floors_t_minus_m():
    history = history_between(40.0, 70.0)
    now = history.latest  # 69.993 - 8.5 = 61.493 -> 61
    out = build_attack("dpda", {"delay_s": 8.5}).perceive(now, history, now)
    assert out.gap_m == pytest.approx(20.0 + 60.984)  # 61 s falls between 60.984 and 61.017


def test_dpda_history_reaches_back_far_enough():
    assert build_attack("dpda", {"delay_s": 9.0}).history_s >= 9.0 + 1.0


# --------------------------------------------------------------------------- PA

def test_pa_substitutes_the_immediate_predecessors_messages():
    now = chain_at(70.0, speeds=[15.0, 14.0, 16.5, 12.0], gaps=[10.0, 30.0, 7.0, 22.0])
    out = build_attack("pa").perceive(now, History(), now)
    assert out.speed_mps == 15.0  # v_i, own and current
    assert out.gap_m == 30.0  # s_j with j = i - 1
    assert out.relative_speed_mps == pytest.approx(16.5 - 14.0)  # v_{j-1} - v_j


def test_pa_source_offset_two_takes_the_vehicle_two_ahead():
    now = chain_at(70.0, speeds=[15.0, 14.0, 16.5, 12.0], gaps=[10.0, 30.0, 7.0, 22.0])
    attack = build_attack("pa", {"source_offset": 2})
    assert attack.vehicles_ahead >= 3
    out = attack.perceive(now, History(), now)
    assert out.gap_m == 7.0
    assert out.relative_speed_mps == pytest.approx(12.0 - 16.5)
    assert out.speed_mps == 15.0


# --------------------------------------------------------------------------- FA

def test_fa_equation_freezes_the_own_speed_input_and_keeps_gap_and_relative_speed_live():
    onset = chain_at(60.0, speeds=[14.0, 13.0], gaps=[20.0, 25.0])
    now = chain_at(75.0, speeds=[11.0, 12.5], gaps=[16.0, 25.0])
    out = build_attack("fa").perceive(now, History(), onset)
    assert out.speed_mps == 14.0  # v(t~)
    assert out.gap_m == 16.0  # live s
    assert out.relative_speed_mps == pytest.approx(12.5 - 11.0)  # live dv = v_l - v
    assert out.forced_speed_mps is None


def test_fa_hold_forces_the_onset_speed_on_the_vehicle():
    onset = chain_at(60.0, speeds=[14.0, 13.0], gaps=[20.0, 25.0])
    now = chain_at(75.0, speeds=[11.0, 12.5], gaps=[16.0, 25.0])
    out = build_attack("fa", {"mode": "hold"}).perceive(now, History(), onset)
    assert out.forced_speed_mps == 14.0
    assert (out.speed_mps, out.gap_m) == (11.0, 16.0)


# --------------------------------------------------------------------------- BA

def test_ba_paper_worked_example_s1_s0_s9_is_75_and_is_capped_to_50():
    # vehicle 1 follows 10, 9, 8 on the ring; 25 m gaps: s_1 + s_0 + s_9 = 75 m > phi = 50 m
    now = chain_at(61.0, speeds=[15.0, 14.0, 13.0, 18.0], gaps=[25.0, 25.0, 25.0, 25.0])
    out = build_attack("ba").perceive(now, History(), now)
    assert sum(now.gap_of(z) for z in range(3)) == 75.0
    assert out.gap_m == 50.0
    assert out.relative_speed_mps == pytest.approx(18.0 - 15.0)  # v_j - v_i, j = vehicle 8 (3rd ahead)
    assert out.speed_mps == 15.0


def test_ba_sum_below_the_cap_is_the_sum_of_the_gaps():
    now = chain_at(61.0, speeds=[15.0, 14.0, 13.0, 18.0], gaps=[10.0, 12.0, 9.0, 40.0])
    out = build_attack("ba").perceive(now, History(), now)
    assert out.gap_m == pytest.approx(31.0)


def test_ba_include_lengths_adds_the_hidden_vehicles_lengths():
    now = chain_at(61.0, speeds=[15.0, 14.0, 13.0, 18.0], gaps=[10.0, 12.0, 9.0, 40.0], lengths=[5.0, 4.0, 6.5, 5.0])
    out = build_attack("ba", {"include_lengths": True}).perceive(now, History(), now)
    assert out.gap_m == pytest.approx(31.0 + 4.0 + 6.5)  # the two hidden vehicles, not i nor j
    capped = build_attack("ba", {"include_lengths": True, "max_gap_m": 40.0}).perceive(now, History(), now)
    assert capped.gap_m == 40.0


def test_ba_hidden_one_and_zero():
    now = chain_at(61.0, speeds=[15.0, 14.0, 13.0, 18.0], gaps=[10.0, 12.0, 9.0, 40.0])
    one = build_attack("ba", {"hidden": 1}).perceive(now, History(), now)
    assert (one.gap_m, one.relative_speed_mps) == (pytest.approx(22.0), pytest.approx(13.0 - 15.0))
    zero = build_attack("ba", {"hidden": 0}).perceive(now, History(), now)
    assert zero == Perceived.truth(now)


# --------------------------------------------------------------------------- AVA

def test_ava_default_gain_is_one_plus_k_sin_of_omega_t_since_onset():
    onset = chain_at(60.0, speeds=[14.0, 13.0], gaps=[20.0, 25.0])
    now = chain_at(60.0 + math.pi / 2, speeds=[15.0, 13.0], gaps=[18.0, 25.0])
    out = build_attack("ava").perceive(now, History(), onset)
    assert out.speed_mps == pytest.approx(15.0 * 1.002)
    assert out.gap_m == 18.0
    assert out.relative_speed_mps == pytest.approx(13.0 - 15.0)  # true dv


def test_ava_phi_starts_at_zero_at_onset_and_scales_with_omega():
    onset = chain_at(60.0, speeds=[14.0, 13.0], gaps=[20.0, 25.0])
    assert build_attack("ava").perceive(onset, History(), onset).speed_mps == pytest.approx(14.0)
    now = chain_at(60.0 + math.pi / 4, speeds=[15.0, 13.0], gaps=[18.0, 25.0])  # omega 2: phi = pi/2
    out = build_attack("ava", {"omega_radps": 2.0, "k": 0.1}).perceive(now, History(), onset)
    assert out.speed_mps == pytest.approx(15.0 * 1.1)


@pytest.mark.parametrize(("form", "elapsed_s", "gain"), [("sin", math.pi / 6, 0.5), ("cos", math.pi / 3, 0.5), ("cos", 0.0, 1.0), ("sin", 0.0, 0.0)])
def test_ava_sin_and_cos_forms(form, elapsed_s, gain):
    onset = chain_at(60.0, speeds=[14.0, 13.0], gaps=[20.0, 25.0])
    now = chain_at(60.0 + elapsed_s, speeds=[12.0, 13.0], gaps=[18.0, 25.0])
    out = build_attack("ava", {"form": form}).perceive(now, History(), onset)
    assert out.speed_mps == pytest.approx(12.0 * gain, abs=1e-12)


# --------------------------------------------------------------------------- MA

@pytest.mark.parametrize("delay_s", [6.0, 9.0])
@pytest.mark.parametrize("offset", [1, 2])
def test_ma_is_pa_on_the_message_at_floor_t_minus_m(delay_s, offset):
    history = History()
    ma = build_attack("ma", {"delay_s": delay_s, "source_offset": offset})
    pa = build_attack("pa", {"source_offset": offset})
    checked = 0
    for t in sumo_times(45.0, 75.0):
        history.append(time_coded(t))
        if t < 60.0:
            continue
        now = history.latest
        out = ma.perceive(now, history, now)
        past = history.at(math.floor(t - delay_s))
        expected = pa.perceive(past, history, past)
        assert out.gap_m == expected.gap_m
        assert out.relative_speed_mps == expected.relative_speed_mps
        assert out.speed_mps == now.speed_mps
        checked += 1
    assert checked > 400
    # and by hand at one instant: 74.976 - 9 = 65.976 -> 65 s -> sample 64.977 s; j = 1st ahead
    if (delay_s, offset) == (9.0, 1):
        assert out.gap_m == pytest.approx(20.0 + 3 + 64.977)


def test_ma_default_delay_is_nine_seconds():
    assert build_attack("ma").delay_s == 9.0


# --------------------------------------------------------------------------- the contract

ATTACKS = sorted(registered())
UNIT_SUFFIXES = {"_s": "s", "_m": "m", "_mps": "m/s", "_mps2": "m/s^2", "_radps": "rad/s"}


def synthetic(cls: type[Attack]) -> tuple[Perception, History, Perception]:
    attack = cls()
    depth = attack.vehicles_ahead + 1
    horizon = attack.history_s
    history = History(horizon)
    for t in sumo_times(60.0 - horizon - 1.0, 75.0):
        history.append(time_coded(t, depth))
    onset = history.at(60.0)
    return history.latest, history, onset


def test_the_paper_attacks_are_registered():
    assert {"none", "dpda", "pa", "fa", "ba", "ava", "ma"} <= set(ATTACKS)


@pytest.mark.parametrize("name", ATTACKS)
def test_contract_description(name):
    cls = registered()[name]
    assert cls.name == name
    assert cls.summary.strip() and cls.equation.strip()
    assert re.search(r"a(_i)?\(t\) = f\(theta", cls.__doc__ or ""), "the docstring must state the equation"
    module_doc = __import__(cls.__module__, fromlist=["_"]).__doc__ or ""
    assert name == "none" or re.search(r"Eq\.", module_doc), "the module docstring must cite the paper's equation"


@pytest.mark.parametrize("name", ATTACKS)
def test_contract_perceive_on_a_synthetic_chain_is_finite(name):
    cls = registered()[name]
    now, history, onset = synthetic(cls)
    out = cls().perceive(now, history, onset)
    assert isinstance(out, Perceived)
    assert all(math.isfinite(x) for x in (out.speed_mps, out.gap_m, out.relative_speed_mps))
    assert out.forced_speed_mps is None or math.isfinite(out.forced_speed_mps)


@pytest.mark.parametrize("name", ATTACKS)
def test_contract_parameters_have_units_docs_and_defaults(name):
    cls = registered()[name]
    built = build_attack(name)
    assert built == cls()
    for p in parameters(cls):
        assert p["doc"].strip(), f"{name}.{p['name']} has no doc"
        assert isinstance(p["unit"], str)
        for suffix, unit in UNIT_SUFFIXES.items():
            if p["name"].endswith(suffix):
                assert p["unit"] == unit, f"{name}.{p['name']}: unit {p['unit']!r}, name says {unit!r}"
        assert getattr(built, p["name"]) == p["default"]
        assert build_attack(name, {p["name"]: p["default"]}) == built


@pytest.mark.parametrize("name", ATTACKS)
def test_contract_bad_parameters_are_config_errors(name):
    cls = registered()[name]
    with pytest.raises(ConfigError) as exc:
        build_attack(name, {"no_such_parameter": 1})
    assert exc.value.field == "no_such_parameter"
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        kind = hints[f.name]
        with pytest.raises(ConfigError):
            build_attack(name, {f.name: [1, 2]})  # wrong type for every kind
        if kind in (int, float):
            with pytest.raises(ConfigError):
                build_attack(name, {f.name: "six"})
        if kind is float:
            with pytest.raises(ConfigError):
                build_attack(name, {f.name: math.nan})
            with pytest.raises(ConfigError):
                build_attack(name, {f.name: math.inf})
        minimum = f.metadata.get("minimum")
        if minimum is not None:
            with pytest.raises(ConfigError):
                build_attack(name, {f.name: kind(minimum - 1)})
        maximum = f.metadata.get("maximum")
        if maximum is not None:
            with pytest.raises(ConfigError):
                build_attack(name, {f.name: kind(maximum + 1)})
        if f.metadata.get("choices"):
            with pytest.raises(ConfigError):
                build_attack(name, {f.name: "not-a-choice"})


@pytest.mark.parametrize("name", ["dpda", "ma"])
def test_negative_delay_is_refused(name):
    with pytest.raises(ConfigError) as exc:
        build_attack(name, {"delay_s": -1.0})
    assert exc.value.field == "delay_s"


def test_unknown_attack_is_a_config_error():
    with pytest.raises(ConfigError) as exc:
        build_attack("teleport")
    assert "teleport" in str(exc.value)


def test_the_registry_refuses_a_duplicate_name():
    before = registered()

    with pytest.raises(ValueError, match="already registered"):

        @register
        @dataclasses.dataclass(frozen=True)
        class AnotherDpda(Attack):
            """a(t) = f(theta, v, s, dv)"""

            name = "dpda"

    assert registered() == before
    assert registered()["dpda"].__name__ != "AnotherDpda"
