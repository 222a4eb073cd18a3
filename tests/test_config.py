"""Scenario files: the bundled paper scenarios, validation errors naming file and field, overrides."""

from __future__ import annotations

import dataclasses

import pytest

from sumo_attacks.run.scenario import apply_overrides, load_scenario, validate
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.tomlio import load_toml

PAPER_SCENARIOS = {
    "paper-I": ((1, 6), ("1",)),
    "paper-II": ((1, 3, 5, 7), ("1", "5")),
    "paper-III": ((1, 3, 5, 7, 9), ("1", "5", "9")),
    "paper-IV": ((1, 3, 5, 6, 7), ("1", "5", "6")),
}


@pytest.mark.parametrize("name", sorted(PAPER_SCENARIOS))
def test_bundled_scenarios_have_the_papers_indices(name):
    acc, attacked = PAPER_SCENARIOS[name]
    sc = load_scenario(name)
    assert sc.name == name
    assert sc.fleet.acc_vehicles == acc
    assert sc.attack.targets == attacked
    assert sc.fleet.vehicles == 10 and sc.fleet.initial_gap_m == 25.0
    assert sc.ring.length_m == 300.0
    assert sc.simulation.duration_s == 120.0 and sc.simulation.step_length_s == pytest.approx(0.033)
    assert [(p.name, p.start_s, p.end_s) for p in sc.phases] == [
        ("pre", 30.0, 60.0), ("during", 60.0, 90.0), ("post", 90.0, 120.0),
    ]
    assert sc.attack.window_s == (60.0, 90.0)
    assert sc.attack.name == "none"


def _error(path, **overrides) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path), overrides or None)
    return info.value


@pytest.mark.parametrize(
    ("replacement", "field", "words"),
    [
        (("length_m = 300.0", 'length_m = "long"'), "ring.length_m", "number"),
        (("length_m = 300.0", "length_m = -5.0"), "ring.length_m", "positive"),
        (("length_m = 300.0", "length_m = nan"), "ring.length_m", "finite"),
        (("lanes = 1", "lanes = 1.5"), "ring.lanes", "whole number"),
        (("seed = 42", 'seed = "abc"'), "simulation.seed", "whole number"),
        (("lanes = 1", "lanes = 1\nwidth_m = 3.2"), "ring.width_m", "unknown key"),
        (("[ring]", "[rings]"), "rings", "unknown section"),
        (("window_s = [60.0, 90.0]", "window_s = [60.0, 130.0]"), "attack.window_s", "duration_s"),
        (("during = [60.0, 90.0]", "during = [90.0, 60.0]"), "phases.during", "start_s < end_s"),
        (("targets = [1, 5, 6]", "targets = [1, 5, 11]"), "attack.targets", "vehicle 11 does not exist"),
        (("acc_vehicles = [1, 3, 5, 6, 7]", "acc_vehicles = [0, 3]"), "fleet.acc_vehicles", "does not exist"),
        (('powertrain = "ev"', 'powertrain = "diesel"'), "fleet.powertrain", "ev, ice"),
        (("initial_gap_m = 25.0", "initial_gap_m = 26.0"), "fleet.initial_gap_m", "the ring has"),
        (("step_length_s = 0.033", "step_length_s = 0.0333"), "simulation.step_length_s", "milliseconds"),
    ],
)
def test_bad_field_names_file_and_field(scenario_file, replacement, field, words):
    path = scenario_file("paper-IV", replacement)
    err = _error(path)
    assert err.source == str(path)
    assert err.field == field
    assert words in err.problem
    assert str(path) in str(err) and field in str(err)


def test_missing_required_key(scenario_file):
    path = scenario_file("paper-IV", ("vehicles = 10\n", ""))
    err = _error(path)
    assert (err.source, err.field) == (str(path), "fleet.vehicles")


def test_unknown_attack_names_the_attack_field(scenario_file):
    path = scenario_file("paper-IV", ('name = "none"', 'name = "teleport"'))
    err = _error(path)
    assert err.field == "attack.name"


def test_malformed_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[ring\nlength_m = 300\n", encoding="utf-8")
    err = _error(path)
    assert err.source == str(path) and "TOML" in err.problem


def test_unknown_scenario_name():
    with pytest.raises(ConfigError) as info:
        load_scenario("paper-V")
    assert info.value.field == "paper-V"
    assert "unknown scenario" in info.value.problem and "paper-IV" in info.value.problem


def test_missing_scenario_file(tmp_path):
    err = _error(tmp_path / "nowhere.toml")
    assert "not found" in err.problem


def test_overrides_make_a_new_config_and_leave_the_input_alone(bundled_scenario_text, tmp_path):
    path = tmp_path / "iv.toml"
    path.write_text(bundled_scenario_text("paper-IV"), encoding="utf-8")
    data = load_toml(path)
    before = repr(data)
    changed, paths = apply_overrides(data, {"simulation.seed": 7, "delay_s": 6.0, "fleet.powertrain": "ice"})
    assert repr(data) == before  # the input dict is not edited in place
    assert paths == {"simulation.seed", "attack.params.delay_s", "fleet.powertrain"}
    assert changed["simulation"]["seed"] == 7 and changed["attack"]["params"] == {"delay_s": 6.0}

    base = load_scenario(str(path))
    other = load_scenario(str(path), {"simulation.seed": 7, "fleet.powertrain": "ice"})
    assert (base.simulation.seed, base.fleet.powertrain) == (42, "ev")
    assert (other.simulation.seed, other.fleet.powertrain) == (7, "ice")
    with pytest.raises(dataclasses.FrozenInstanceError):
        other.simulation.seed = 3  # type: ignore[misc]


def test_bad_override_is_marked_as_overridden():
    with pytest.raises(ConfigError) as info:
        load_scenario("paper-IV", {"simulation.seed": "abc"})
    err = info.value
    assert err.field == "simulation.seed" and err.source == "paper-IV"  # the bundled scenario by name
    assert str(err) == "paper-IV: --set simulation.seed=abc: expected a whole number, got str 'abc'"  # the option as typed


def test_bad_value_in_file_is_not_marked_as_overridden(scenario_file):
    path = scenario_file("paper-IV", ("seed = 42", "seed = -1"))
    err = _error(path, **{"fleet.powertrain": "ice"})
    assert err.field == "simulation.seed" and "overridden" not in err.source


def test_resolved_config_round_trips():
    sc = load_scenario("paper-II", {"fleet.powertrain": "ice"})
    again = validate(sc.to_dict(), "run.json")
    assert again == dataclasses.replace(sc, source="run.json")
