"""The one description of a run (sumo_attacks/run/config.py) and where its phases come from. No SUMO."""

from __future__ import annotations

import math

import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import Schedule
from sumo_attacks.run.config import RUN_KEYS, RunConfig, from_settings
from sumo_attacks.run.metrics import PhaseAccumulator
from sumo_attacks.run.phases import phases_for


def _phases(config: RunConfig) -> dict[str, tuple[float, float]]:
    return {p.name: (p.start_s, p.end_s) for p in config.scenario.phases}


def test_a_new_window_moves_the_ring_phases_with_it():
    config = from_settings({"scenario": "paper-IV", "attack": "dpda", "window": "40:70"})
    assert _phases(config) == {"pre": (10.0, 40.0), "during": (40.0, 70.0), "post": (70.0, 100.0)}
    assert config.plan.windows_s == ((40.0, 70.0),)


def test_phases_are_cut_at_the_run_start_and_end():
    config = from_settings({"scenario": "paper-IV", "window": "10:110"})
    assert _phases(config) == {"pre": (0.0, 10.0), "during": (10.0, 110.0), "post": (110.0, 120.0)}
    config = from_settings({"scenario": "paper-IV", "window": "0:120"})
    assert _phases(config) == {"during": (0.0, 120.0)}  # nothing before or after the window


def test_a_during_phase_that_is_not_the_window_is_refused():
    with pytest.raises(ConfigError) as exc:
        from_settings({"scenario": "paper-IV", "window": "40:70", "phases.during": [60.0, 90.0]})
    assert exc.value.field == "phases.during" and "not the attack window" in exc.value.problem


def test_the_bundled_windows_keep_the_paper_phases():
    config = from_settings({"scenario": "paper-II"})
    assert _phases(config) == {"pre": (30.0, 60.0), "during": (60.0, 90.0), "post": (90.0, 120.0)}


def test_during_of_several_windows_is_their_union_not_the_gaps():
    """The gap between two windows belongs to no phase; the windows themselves to `during`."""
    phases = phases_for(Schedule(((10.0, 20.0), (30.0, 40.0))), 0.0, 50.0)
    acc = PhaseAccumulator(phases)
    for t in range(0, 50):
        speed = 1.0 if 20 <= t < 30 else 5.0  # the vehicle crawls only between the windows
        acc.add(float(t), "v", speed, None)
    by_name = {m.phase: m for m in acc.result()}
    assert by_name["during"].v_avg_mps == pytest.approx(5.0)  # 20 samples, none from the gap
    assert by_name["during"].vsd_mean_mps == pytest.approx(0.0)
    assert by_name["pre"].v_avg_mps == pytest.approx(5.0) and by_name["post"].v_avg_mps == pytest.approx(5.0)


@pytest.fixture
def cfg_file(tmp_path):
    path = tmp_path / "my.sumocfg"
    path.write_text("<configuration/>\n", encoding="utf-8")
    return path


def test_a_sumocfg_config_reads_back_from_its_record(cfg_file):
    settings = {"sumocfg": str(cfg_file), "attack": "ba", "hidden": 3, "targets": "fraction:0.2,type:acc", "window": "50:200",
                "intermittent": "10:30", "seed": 9, "fcd_scope": "attacked", "fcd_radius_m": 40.0, "lookahead_m": 300.0,
                "follow_model": "idm", "backend": "traci", "sumo_args": ["--step-length", "0.5"]}
    config = from_settings(settings)
    again = RunConfig.from_record(config.to_record())
    assert again == config
    assert again.fcd_radius_m == 40.0 and again.plan.windows_s == ((50.0, 60.0), (80.0, 90.0), (110.0, 120.0), (140.0, 150.0),
                                                                   (170.0, 180.0))
    assert again.plan.params_dict == {"hidden": 3} and again.sumo_args == ("--step-length", "0.5")


def test_a_ring_config_reads_back_and_a_tampered_plan_is_refused():
    config = from_settings({"scenario": "paper-IV", "attack": "dpda", "delay_s": 6.0, "devices": True, "seed": 3})
    record = config.to_record()
    again = RunConfig.from_record(record)
    assert again.scenario.to_dict() == config.scenario.to_dict() and again.scenario.phases == config.scenario.phases
    assert again.replace(scenario=None) == config.replace(scenario=None)  # plan, flags, backend, outputs
    record["plan"]["seed"] = 4
    with pytest.raises(ConfigError) as exc:
        RunConfig.from_record(record)
    assert exc.value.field == "run_config.plan.seed"


def test_command_truth_is_off_by_default_recorded_and_read_back(cfg_file):
    common = {"sumocfg": str(cfg_file), "targets": "fraction:0.1", "window": "1:2"}
    assert from_settings(common).plan.command_truth is False  # a truthful step is SUMO's own
    config = from_settings({**common, "command_truth": True})
    assert config.plan.command_truth is True and config.plan.params == ()  # a run setting, not an attack parameter
    record = config.to_record()
    assert record["plan"]["command_truth"] is True and RunConfig.from_record(record) == config
    assert RunConfig.from_record(from_settings(common).to_record()).plan.command_truth is False
    del record["plan"]["command_truth"]  # a record from before the setting: every step was commanded
    assert RunConfig.from_record(record).plan.command_truth is True
    ring = from_settings({"scenario": "paper-IV", "follow_model": "own", "command_truth": True})  # idm: refused (no-op)
    assert ring.plan.command_truth is True and RunConfig.from_record(ring.to_record()).plan.command_truth is True


def test_attach_refuses_a_command_truth_that_is_not_a_flag():
    from sumo_attacks.run.plan_keywords import make_plan

    assert make_plan("ba", {}, "fraction:0.1", [(0, 10)], 1, command_truth=True).command_truth is True
    with pytest.raises(ConfigError) as exc:
        make_plan("ba", {}, "fraction:0.1", [(0, 10)], 1, command_truth="yes")
    assert exc.value.field == "command_truth"


def test_defaults_follow_the_source(cfg_file):
    assert from_settings({"scenario": "paper-I"}).plan.follow_model == "idm"  # the paper's model on its ring
    sumocfg = from_settings({"sumocfg": str(cfg_file), "targets": "fraction:0.1", "window": "1:2"})
    assert sumocfg.plan.follow_model == "own" and sumocfg.backend == "libsumo"
    assert from_settings({"scenario": "paper-I", "gui": True}).backend == "traci"


@pytest.mark.parametrize("settings, field", [
    ({"scenario": "paper-I", "intermittent": "1:2"}, "intermittent"),
    ({"scenario": "paper-I", "follow_model": "krauss"}, "--follow-model"),
    ({"scenario": "paper-I", "seed": -1}, "seed"),
    ({"scenario": "paper-I", "mitigation": 1}, "mitigation"),
    ({"scenario": "paper-I", "sumocfg": "x.sumocfg"}, "scenario"),
    ({"scenario": "paper-I", "fcd_attributes": "some"}, "fcd_attributes"),
    ({"scenario": "paper-I", "fcd_attributes": 1}, "fcd_attributes"),
    ({"scenario": "paper-I", "command_truth": "yes"}, "command_truth"),
])
def test_bad_settings_name_their_field(settings, field):
    with pytest.raises(ConfigError) as exc:
        from_settings(settings)
    assert field in (exc.value.field, exc.value.source)


def test_every_run_option_is_a_settings_key():
    """`sumo-attacks run`'s options map onto RUN_KEYS (so every one is a sweep key too)."""
    from sumo_attacks.cli import build_parser
    from sumo_attacks.commands.run_cmd import OPTION_OF

    parser = build_parser()
    run = parser._subparsers._group_actions[0].choices["run"]
    flags = {opt for action in run._actions for opt in action.option_strings if opt.startswith("--")}
    flags -= {"--help", "--out", "--set", "--plan"}  # --set and --plan are sources of settings, not settings
    key_of = {flag: key for key, flag in OPTION_OF.items()}
    assert flags <= set(key_of), sorted(flags - set(key_of))
    assert {key_of[f] for f in flags} <= set(RUN_KEYS)
    assert not math.isnan(len(RUN_KEYS))


def test_the_figures_fcd_is_a_ring_setting_recorded_only_when_set(cfg_file):
    plain = from_settings({"scenario": "paper-I"})
    assert plain.fcd_attributes == "all" and "fcd_attributes" not in plain.to_record()  # older run.json files stay the same
    figures = from_settings({"scenario": "paper-I", "fcd": "gzip", "fcd_attributes": "figures"})
    assert figures.to_record()["fcd_attributes"] == "figures"
    assert RunConfig.from_record(figures.to_record()).fcd_attributes == "figures"
    with pytest.raises(ConfigError, match="only for the ring"):  # a --sumocfg run's metrics read its FCD
        from_settings({"sumocfg": str(cfg_file), "targets": "ids:a", "window": "1:2", "fcd_attributes": "figures"})
    with pytest.raises(ConfigError, match="platoon"):  # so does a platoon run's
        from_settings({"scenario": "platoon-cacc", "fcd_attributes": "figures"})


def test_the_figures_fcd_is_parquet_only_where_every_vehicle_has_a_leader():
    """SUMO's Parquet writer stops at a value whose type differs from the first row's: a vehicle without a
    leader writes an integer -1. So the figures' FCD is Parquet only on a one-lane ring of two or more
    vehicles that the leader search spans; anything else keeps the CSV (sources.fcd_name)."""
    from dataclasses import replace

    from sumo_attacks.run.sources import fcd_name

    figures = from_settings({"scenario": "paper-I", "fcd": "gzip", "fcd_attributes": "figures"})
    assert fcd_name(figures) == "fcd.parquet"
    assert fcd_name(from_settings({"scenario": "paper-I", "fcd": "gzip"})) == "fcd.csv.gz"
    assert fcd_name(from_settings({"scenario": "paper-I", "fcd": "keep", "fcd_format": "xml"})) == "fcd.xml"
    s = figures.scenario
    for changed in (replace(s, ring=replace(s.ring, lanes=2)), replace(s, fleet=replace(s.fleet, vehicles=1)),
                    replace(s, simulation=replace(s.simulation, lookahead_m=s.ring.length_m - 1))):
        assert fcd_name(replace(figures, scenario=changed)) == "fcd.csv.gz"
    assert fcd_name(replace(figures, scenario=replace(s, simulation=replace(s.simulation, lookahead_m=s.ring.length_m)))) == "fcd.parquet"


@pytest.mark.parametrize("scope", ["all", "none"])
def test_an_fcd_radius_without_the_attacked_scope_is_refused(cfg_file, scope):
    """Before: silently ignored (the FCD of all vehicles, or none, has no radius to add)."""
    settings = {"sumocfg": str(cfg_file), "attack": "ba", "targets": "fraction:0.2", "window": "50:200",
                "fcd_radius_m": 40.0, "fcd_scope": scope}
    with pytest.raises(ConfigError) as info:
        from_settings(settings)
    assert info.value.source == "--fcd-radius" and "needs --fcd-scope attacked" in str(info.value)
    assert from_settings({**settings, "fcd_radius_m": 0.0}).fcd_scope == scope
