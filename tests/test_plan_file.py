"""The plan file of --sumocfg runs and attach (sumo_attacks/run/plan_file.py) and the `param` target clause."""

from __future__ import annotations

from pathlib import Path

import pytest

from generated_nets import write_straight_road
from sumo_attacks.cli import main
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.targets import TARGET_PARAM_KEY, parse_targets
from sumo_attacks.run.plan_file import load_plan

FULL = """
attack = "ba"
targets = "fraction:0.3"
windows = [[10, 40], [60, 90]]
seed = 7
follow_model = "idm"
lookahead_m = 300

[params]
hidden = 3

[outputs]
dir = "results"
fcd_scope = "attacked"
fcd_radius_m = 25
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "plan.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_full_plan_file_reads_into_the_attack_plan_and_its_settings(tmp_path):
    got = load_plan(_write(tmp_path, FULL))
    plan = got.plan
    assert (plan.attack, plan.params_dict, plan.targets, plan.windows_s) == ("ba", {"hidden": 3}, "fraction:0.3",
                                                                             ((10.0, 40.0), (60.0, 90.0)))
    assert (plan.seed, plan.follow_model, plan.lookahead_m) == (7, "idm", 300.0)
    assert got.out == tmp_path / "results"  # relative to the plan file
    assert got.settings["fcd_scope"] == "attacked" and got.settings["fcd_radius_m"] == 25.0
    assert got.settings["window"] == "10:40,60:90" and got.settings["hidden"] == 3
    assert plan.command_truth is False and "command_truth" not in got.settings
    marked = load_plan(_write(tmp_path, "command_truth = true\n" + FULL.replace('"idm"', '"own"')))  # idm: refused (a no-op)
    assert marked.plan.command_truth is True and marked.settings["command_truth"] is True
    assert "command_truth" not in marked.plan.params_dict


def test_schedule_options_and_defaults(tmp_path):
    got = load_plan(_write(tmp_path, 'targets = "param"\nwindow = "0:100"\nintermittent = "10:30"\n'))
    assert got.plan.attack == "none" and got.plan.follow_model == "own" and got.out is None
    assert got.plan.windows_s[:2] == ((0.0, 10.0), (30.0, 40.0))


@pytest.mark.parametrize("text, field", [
    (FULL.replace('attack = "ba"', 'attack = "nope"'), "attack"),
    (FULL.replace("hidden = 3", "hidden = -1"), "params.hidden"),
    (FULL.replace("hidden = 3", "bogus = 1"), "params.bogus"),
    (FULL.replace('targets = "fraction:0.3"', 'targets = "fraction:3"'), "targets"),
    (FULL.replace('targets = "fraction:0.3"', ""), "targets"),
    (FULL.replace("[[10, 40], [60, 90]]", "[[40, 10]]"), "windows[0]"),
    (FULL.replace("windows = [[10, 40], [60, 90]]", 'windows = "10:40"'), "windows"),
    (FULL.replace("seed = 7", "seed = -1"), "seed"),
    (FULL.replace('follow_model = "idm"', 'follow_model = "krauss"'), "follow_model"),
    (FULL.replace("lookahead_m = 300", "lookahead_m = 0"), "lookahead_m"),
    ("command_truth = 1\n" + FULL, "command_truth"),
    (FULL.replace('fcd_scope = "attacked"', 'fcd_scope = "some"'), "outputs.fcd_scope"),
    (FULL.replace('fcd_scope = "attacked"', 'fcd_scope = "all"'), "outputs.fcd_radius_m"),
    ('colour = "red"\n' + FULL, "colour"),
    (FULL.replace("[outputs]", "[outputs]\nformat = 1"), "outputs.format"),
])
def test_bad_plan_files_name_the_file_and_field(tmp_path, text, field):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_plan(path)
    assert err.value.source == str(path)
    assert err.value.field == field, str(err.value)


def test_cli_plan_requires_sumocfg_and_reports_one_line(tmp_path, capsys):
    path = _write(tmp_path, FULL.replace("seed = 7", "seed = true"))
    assert main(["run", "paper-IV", "--plan", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "--plan" in capsys.readouterr().err
    cfg = tmp_path / "x.sumocfg"
    cfg.write_text("<configuration/>")
    assert main(["run", "--sumocfg", str(cfg), "--plan", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{path}: seed" in err[0]


def test_a_plan_file_may_leave_the_targets_and_windows_to_the_command_line(tmp_path, capsys):
    """Before, `--plan` with `--targets`/`--window` on the command line (which win) still said the
    file's targets were required."""
    from sumo_attacks.cli import build_parser
    from sumo_attacks.commands.run_cmd import settings_from

    path = _write(tmp_path, 'attack = "ba"\n[params]\nhidden = 1\n')
    cfg = tmp_path / "x.sumocfg"
    cfg.write_text("<configuration/>")
    args = build_parser().parse_args(["run", "--sumocfg", str(cfg), "--plan", str(path), "--targets", "fraction:0.1",
                                      "--window", "10:20", "--out", str(tmp_path / "o")])
    settings = settings_from(args)
    assert (settings["attack"], settings["hidden"], settings["targets"], settings["window"]) == ("ba", 1, "fraction:0.1", "10:20")
    assert load_plan(path, given=frozenset({"targets", "window"})).plan is None
    for missing, flags in (("targets", ["--window", "10:20"]), ("windows", ["--targets", "fraction:0.1"])):
        assert main(["run", "--sumocfg", str(cfg), "--plan", str(path), *flags, "--out", str(tmp_path / "o")]) == 2
        assert f"{path}: {missing}" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="targets"):  # attach and sweeps take the whole plan from the file
        load_plan(path)


def test_an_unknown_attack_or_parameter_of_a_sumocfg_run_names_the_option(tmp_path, capsys):
    """Before: `attack: attack: unknown attack` (the registry's own names, not the option's)."""
    cfg = tmp_path / "x.sumocfg"
    cfg.write_text("<configuration/>")
    common = ["run", "--sumocfg", str(cfg), "--targets", "fraction:0.1", "--window", "1:5", "--out", str(tmp_path / "o")]
    assert main([*common, "--attack", "nosuch"]) == 2
    assert capsys.readouterr().err.startswith("sumo-attacks: error: --attack: unknown attack 'nosuch'")
    assert main([*common, "--attack", "ba", "--set", "foo=1"]) == 2
    assert capsys.readouterr().err.startswith("sumo-attacks: error: --set foo: unknown parameter of attack 'ba'")


def test_param_clause_parses_and_matches_true_values_only():
    spec = parse_targets("param")
    assert spec.param_key == TARGET_PARAM_KEY
    assert spec.matches("a", None, "true") and spec.matches("a", None, "1")
    assert not spec.matches("a", None, "") and not spec.matches("a", None, "false")
    assert parse_targets("param:my.flag,fraction:1").param_key == "my.flag"
    with pytest.raises(ConfigError):
        parse_targets("param:a,param:b")


# ------------------------------------------------------------------ with SUMO

@pytest.fixture
def marked_road(tmp_path) -> Path:
    write_straight_road(tmp_path, length_m=800.0, speed_mps=20.0)
    (tmp_path / "r.rou.xml").write_text(
        f'<routes><vType id="plain" sigma="0"/><vType id="marked" sigma="0"><param key="{TARGET_PARAM_KEY}" value="true"/></vType>'
        '<route id="r" edges="AB"/>'
        '<vehicle id="p0" type="plain" route="r" depart="0"/>'
        f'<vehicle id="p1" type="plain" route="r" depart="3"><param key="{TARGET_PARAM_KEY}" value="true"/></vehicle>'
        '<vehicle id="m0" type="marked" route="r" depart="6"/>'
        f'<vehicle id="p2" type="plain" route="r" depart="9"><param key="{TARGET_PARAM_KEY}" value="false"/></vehicle>'
        '</routes>')
    cfg = tmp_path / "r.sumocfg"
    cfg.write_text('<configuration><input><net-file value="r.net.xml"/><route-files value="r.rou.xml"/></input>'
                   '<time><begin value="0"/><end value="100"/><step-length value="1"/></time></configuration>')
    return cfg


@pytest.mark.sumo
def test_cli_run_with_a_plan_file_and_param_targets(marked_road, tmp_path):
    import json

    plan = _write(tmp_path, 'attack = "truth"\ntargets = "param"\nwindow = "0:60"\n[outputs]\nfcd_scope = "none"\n')
    out = tmp_path / "out"
    assert main(["run", "--sumocfg", str(marked_road), "--plan", str(plan), "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    assert sorted(record["targeted"]) == ["m0", "p1"]  # the vehicle's own param, or its vType's
    assert record["fcd_scope"] == "none" and record["follow_model"] == "own"
    # an option on the command line wins over the plan file
    assert main(["run", "--sumocfg", str(marked_road), "--plan", str(plan), "--targets", "ids:p0", "--out", str(out)]) == 0
    assert json.loads((out / "run.json").read_text())["targeted"] == ["p0"]


@pytest.mark.sumo
def test_attach_takes_a_plan_file(marked_road, tmp_path):
    import libsumo

    import sumo_attacks

    plan = _write(tmp_path, 'attack = "ba"\ntargets = "param"\nwindows = [[0, 60]]\n[outputs]\ndir = "att"\n')
    libsumo.start(["sumo", "-c", str(marked_road), "--no-step-log", "true"])
    try:
        attachment = sumo_attacks.attach(libsumo, plan=plan)
        while libsumo.simulation.getMinExpectedNumber() > 0:
            libsumo.simulationStep()
        attachment.detach()
    finally:
        libsumo.close()
    assert sorted(attachment.attacked) == ["m0", "p1"]
    assert (tmp_path / "att" / "run.json").is_file()


@pytest.mark.sumo
def test_a_sweep_base_takes_its_defaults_from_a_plan_file(marked_road, tmp_path):
    from sumo_attacks.campaigns.sweep_file import load_sweep

    _write(tmp_path, 'attack = "ba"\ntargets = "param"\nwindow = "0:60"\nseed = 3\n[params]\nhidden = 1\n')
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'[base]\nplan = "plan.toml"\nsumocfg = "{marked_road.name}"\nseed = 5\n[grid]\nattack = ["truth", "ba"]\n')
    runs = load_sweep(sweep).expand()
    settings = [r.settings for r in runs]
    assert [s["attack"] for s in settings] == ["truth", "ba"]  # the grid overrides the plan
    assert all(s["seed"] == 5 and s["targets"] == "param" and s["window"] == "0:60" for s in settings)  # [base] wins, plan fills in
    sweep.write_text('[base]\nplan = "missing.toml"\nsumocfg = "x.sumocfg"\n')
    with pytest.raises(ConfigError) as err:
        load_sweep(sweep)
    assert err.value.source == str(sweep) and err.value.field == "base.plan"
