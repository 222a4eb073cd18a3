"""`sumo_attacks.attach`'s bad input, without SUMO: an error names attach's keyword, the CLI's its flag."""

from __future__ import annotations

import pytest

import sumo_attacks
from sumo_attacks.cli import main
from sumo_attacks.core.errors import ConfigError

NOT_A_CONNECTION = object()  # attach checks its keywords before it looks at the connection


@pytest.mark.parametrize(("keywords", "field", "words"), [
    ({"windows": [(50, 10)]}, "windows", "is not a window 0 <= START < END"),
    ({"windows": [(10, 50), (40, 60)]}, "windows", "windows overlap at 40 s"),
    ({"targets": "fraction:2"}, "targets", "fraction: needs a number in (0, 1]"),
    ({"targets": "nope:1"}, "targets", "expected ids:ID"),
    ({"windows": [(10, 50), (60, 70)], "intermittent": "1:2"}, "intermittent", "needs exactly one windows START:END span"),
    ({"random_onset": 100}, "random_onset", "the windows span"),
    ({"intermittent": "5:1"}, "intermittent", "0 < ON <= PERIOD"),
])
def test_attach_errors_name_the_keyword_not_the_cli_flag(keywords, field, words):
    arguments = {"attack": "ba", "targets": "fraction:0.1", "windows": [(10, 50)], "seed": 1, **keywords}
    with pytest.raises(ConfigError) as info:
        sumo_attacks.attach(NOT_A_CONNECTION, **arguments)
    error = info.value
    assert (error.source, error.field) == ("attach", field), str(error)
    assert words in str(error) and "--" not in str(error), str(error)


def test_an_attack_parameter_is_named_as_a_params_key():
    with pytest.raises(ConfigError) as info:
        sumo_attacks.attach(NOT_A_CONNECTION, attack="ba", params={"hidden": -1}, targets="fraction:0.1", windows=[(10, 50)])
    assert (info.value.source, info.value.field) == ("attach", "params.hidden"), str(info.value)


@pytest.mark.parametrize(("flags", "start"), [
    (["--window", "50:10", "--targets", "fraction:0.1"], "sumo-attacks: error: --window: 50:10: 50:10 is not a window"),
    (["--window", "10:50", "--targets", "fraction:2"], "sumo-attacks: error: --targets: fraction:2: fraction: needs"),
])
def test_the_cli_keeps_naming_its_flags(tmp_path, capsys, flags, start):
    cfg = tmp_path / "x.sumocfg"
    cfg.write_text("<configuration/>", encoding="utf-8")
    assert main(["run", "--sumocfg", str(cfg), "--attack", "ba", *flags, "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.strip().startswith(start)


def test_phases_are_clipped_to_what_the_run_observed():
    from sumo_attacks.core.schedule import Schedule
    from sumo_attacks.run.phases import phases_for

    def spans(windows, begin_s, end_s):
        return [(p.name, p.start_s, p.end_s) for p in phases_for(Schedule(tuple(windows)), begin_s, end_s)]

    assert spans([(20, 50)], 0, 100) == [("pre", 0, 20), ("during", 20, 50), ("post", 50, 100)]  # unchanged
    assert spans([(20, 50)], 100, 150.1) == [("pre", 100, 100), ("during", 100, 100), ("post", 100, 150.1)]  # attached after it
    assert spans([(20, 250)], 0, 120.1) == [("pre", 0, 20), ("during", 20, 120.1), ("post", 120.1, 120.1)]  # closed inside it
    assert spans([(20, 50), (60, 90)], 30, 70) == [("pre", 30, 30), ("during", 30, 70), ("post", 70, 70)]


def test_a_phase_without_samples_is_not_valid():
    from sumo_attacks.core.schedule import Phase
    from sumo_attacks.run.metrics import PhaseAccumulator

    acc = PhaseAccumulator([Phase("pre", 0, 10), Phase("during", 10, 10), Phase("post", 10, 20)])
    acc.add(5.0, "a", 10.0, 20.0)
    acc.add(15.0, "a", 10.0, 20.0)
    assert [(m.phase, m.vehicles, m.valid) for m in acc.result(None)] == [("pre", 1, True), ("during", 0, False), ("post", 1, True)]


@pytest.mark.parametrize(("keywords", "field", "words"), [
    ({"lookahead_m": -1}, "lookahead_m", "expected a finite distance > 0 in m, got -1"),
    ({"lookahead_m": "100"}, "lookahead_m", "got '100'"),
    ({"lookahead_m": float("inf")}, "lookahead_m", "got inf"),
    ({"seed": 2**70}, "seed", "expected a whole number from 0 to 2^31 - 1"),
    ({"windows": [("1", "10")]}, "windows", "expected (start, end) pairs in seconds"),
    ({"windows": [(1, float("nan"))]}, "windows", "expected (start, end) pairs in seconds"),
    ({"params": [1, 2]}, "params", "expected a mapping of parameter names to values"),
    ({"intermittent": 5}, "intermittent", "expected ON:PERIOD in seconds as a string"),
    ({"random_onset": [1]}, "random_onset", "expected a duration in seconds"),
    ({"plan": 5}, "plan", "expected a path, got 5"),
    ({"out": 5}, "out", "expected a path, got 5"),
])
def test_attach_refuses_keywords_of_the_wrong_type_as_the_cli_does(keywords, field, words):
    """Before: accepted silently (a negative look-ahead, a huge seed, string window ends) or a raw
    TypeError/AttributeError from deep inside (params, intermittent, plan, out)."""
    arguments = {"attack": "ba", "targets": "fraction:0.1", "windows": [(10, 50)], "seed": 1, **keywords}
    with pytest.raises(ConfigError) as info:
        sumo_attacks.attach(NOT_A_CONNECTION, **arguments)
    assert (info.value.source, info.value.field) == ("attach", field), str(info.value)
    assert words in str(info.value), str(info.value)
