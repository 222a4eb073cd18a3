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
