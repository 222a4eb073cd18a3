"""Bad input found by trying inputs earlier rounds had not: each case was accepted (and misbehaved),
hung, or ended in a traceback before; now it is one line naming the option, file or field, exit 2,
with nothing written (no SUMO starts in these tests)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from sumo_attacks.cli import main
from sumo_attacks.core.errors import ConfigError


def _main(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 2


def _one_line(capsys, argv: list[str], code: int = 2) -> str:
    assert _main(argv) == code
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.fixture
def no_sumo(monkeypatch):
    import sumo_attacks.run.runner as runner

    def refuse(*args, **kwargs):
        raise AssertionError("bad input reached the runner (SUMO would start)")

    monkeypatch.setattr(runner, "run_scenario", refuse)


# --------------------------------------------------------------------------- empty output paths

@pytest.mark.parametrize("argv", [
    ["run", "paper-IV", "--out", ""],  # before: the run was published into the current folder (swapped with it)
    ["sweep", "dpda-delay", "--out", "", "--dry-run"],
    ["reproduce", "--out", "", "--report-only"],
    ["beyond", "--out", "", "--report-only"],  # before: beyond.md written into the current folder
    ["study", "platoon", "--out", "", "--quick"],  # before: the study ran into the current folder
    ["rerun", "x", "--out", ""],
    ["detect", "x", "--out", ""],
    ["net", "ring", "--output", ""],
    ["plot", "x", "--kind", "curve", "--out", ""],
    ["run", "--sumocfg", "", "--targets", "fraction:0.1", "--window", "1:2", "--out", "D"],
], ids=lambda a: " ".join(a[:2]))
def test_an_empty_path_is_refused(capsys, tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    line = _one_line(capsys, argv)
    assert "expected a path, got ''" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("out_dir", ["", None, 5])
def test_api_run_refuses_an_out_dir_that_is_no_path(out_dir):
    from sumo_attacks import api

    with pytest.raises(ConfigError) as exc:
        api.run({"scenario": "paper-IV"}, out_dir)
    assert exc.value.field == "out_dir"


@pytest.mark.parametrize("argv", [["plot", "{F}", "--kind", "curve", "--out", "{F}/x.png"],
                                  ["net", "ring", "--output", "{F}/x.net.xml"]])
def test_an_output_file_under_a_file_names_the_option(capsys, tmp_path, argv):
    (tmp_path / "f").write_text("a file\n")
    argv = [a.replace("{F}", str(tmp_path / "f")) for a in argv]
    line = _one_line(capsys, argv)
    assert line.startswith(f"sumo-attacks: error: {argv[-2]}: {tmp_path / 'f'}/x.") and "not a folder" in line


def test_a_ring_shorter_than_netconvert_can_make_is_refused(capsys, tmp_path):
    line = _one_line(capsys, ["net", "ring", "--length", "0.3", "--output", str(tmp_path / "r.net.xml")])
    assert "length_m: expected at least 0.4 m" in line and not (tmp_path / "r.net.xml").exists()


# --------------------------------------------------------------------------- windows and schedules

@pytest.mark.parametrize(("window", "intermittent", "onset"), [
    ("1_0:20", None, None), ("\u0665:\u0661\u0665", None, None), ("5:15", "1_0:20", None), ("5:15", None, "1_0"),
])
def test_sumocfg_windows_take_plain_decimal_numbers_only(window, intermittent, onset):
    from sumo_attacks.core.schedule import parse_schedule

    with pytest.raises(ConfigError):  # before: float() took "1_0" as 10 and Arabic-Indic digits as digits
        parse_schedule(window, intermittent, onset)


def test_intermittent_with_a_tiny_period_is_refused_not_looped():
    from sumo_attacks.core.schedule import parse_schedule

    with pytest.raises(ConfigError) as exc:  # before: 1e10 windows built one by one (hours, then out of memory)
        parse_schedule("5:15", "1e-9:1e-9")
    assert exc.value.source == "--intermittent" and "at most 100000" in exc.value.problem


@pytest.mark.parametrize(("window", "step", "begin", "first"), [
    ((0.0, 0.0001), 0.033, 0.0, None), ((60.0, 60.01), 0.033, 0.0, None), ((0.0, 0.034), 0.033, 0.0, 0.033),
    ((5.2, 5.8), 1.0, 0.0, None), ((5.0, 5.5), 1.0, 0.0, 5.0), ((5.2, 5.8), 0.1, 0.0, 5.2), ((10.0, 10.5), 1.0, 0.5, None),
])
def test_the_first_step_a_window_holds(window, step, begin, first):
    from sumo_attacks.core.schedule import first_step_in

    got = first_step_in(window, step, begin)
    assert got == first if first is None else math.isclose(got, first)


@pytest.mark.parametrize("window", ["0:0.0001", "60:60.01"])
def test_a_ring_window_without_a_step_is_refused(capsys, tmp_path, no_sumo, window):
    line = _one_line(capsys, ["run", "paper-IV", "--attack", "dpda", "--window", window, "--out", str(tmp_path / "o")])
    assert f"--window {window} holds no simulation step (steps of 0.033 s)" in line  # before: a baseline run, exit 0


@pytest.fixture
def small_cfg(tmp_path) -> Path:
    (tmp_path / "n.net.xml").write_text("<net/>\n")
    (tmp_path / "r.rou.xml").write_text('<routes><vType id="car"/><vehicle id="v" type="car" depart="0"><route edges="e"/>'
                                        '</vehicle></routes>\n')
    cfg = tmp_path / "c.sumocfg"
    cfg.write_text('<configuration><input><net-file value="n.net.xml"/><route-files value="r.rou.xml"/></input>'
                   '<time><end value="30"/></time></configuration>\n')
    return cfg


def _check_sumocfg(cfg: Path, window: str, sumo_args: list[str] | None = None):
    from sumo_attacks.run.config import from_settings
    from sumo_attacks.run.sources import SumocfgSource

    config = from_settings({"sumocfg": str(cfg), "attack": "ba", "targets": "fraction:0.5", "window": window,
                            "sumo_args": sumo_args or []})
    SumocfgSource(config).check()


@pytest.mark.parametrize(("window", "args", "words"), [
    ("5.2:5.8", [], "holds no simulation step (steps of 1 s from 0 s, {cfg} step-length)"),
    ("5:15", ["--begin", "100"], "starts before the simulation begins (100 s, -- --begin)"),  # before: "c.sumocfg end"
    ("5:15", ["--remote-port", "1"], "SUMO would wait for a TraCI client"),  # before: the run hung
])
def test_sumocfg_checks_before_sumo_starts(small_cfg, window, args, words):
    with pytest.raises(ConfigError) as exc:
        _check_sumocfg(small_cfg, window, args)
    assert words.format(cfg=small_cfg) in str(exc.value)


def test_sumocfg_window_with_steps_is_accepted(small_cfg):
    _check_sumocfg(small_cfg, "5.2:5.8", ["--step-length", "0.1"])


def test_a_remote_port_in_the_sumocfg_is_refused(small_cfg):
    small_cfg.write_text(small_cfg.read_text().replace("</input>", '</input><traci_server><remote-port value="8813"/></traci_server>'))
    with pytest.raises(ConfigError) as exc:
        _check_sumocfg(small_cfg, "5:15")
    assert exc.value.field == "remote-port"


def test_sumocfg_that_is_not_utf8_is_not_called_gzip(capsys, tmp_path):
    cfg = tmp_path / "bin.sumocfg"
    cfg.write_bytes(b"<configuration>\xff\xfe</configuration>")
    line = _one_line(capsys, ["run", "--sumocfg", str(cfg), "--targets", "fraction:0.1", "--window", "1:2", "--out", str(tmp_path / "o")])
    assert "cannot be read as XML" in line and "gzip" not in line


def test_a_route_sumo_cannot_drive_is_bad_input():
    from sumo_attacks.sumo.start_messages import step_failure

    said = "Vehicle 'v' has no valid route. No connection between edge 'A0A1' and edge 'C2C1'."
    error = step_failure(said, "my.sumocfg")
    assert isinstance(error, ConfigError) and str(error) == f"my.sumocfg: SUMO refused it during the run: {said}"
    assert not isinstance(step_failure("something else", "my.sumocfg"), ConfigError)


def test_sumocfg_ids_listed_twice_are_refused():
    from sumo_attacks.core.targets import parse_targets

    with pytest.raises(ConfigError, match="'f.0' is listed twice"):  # as the ring's ids: are
        parse_targets("ids:f.0,f.0", 0)


# --------------------------------------------------------------------------- options that did nothing

@pytest.mark.parametrize(("argv", "option"), [
    (["--message-rate", "5"], "--message-rate"),  # without --messages
    (["--attack", "truth", "--command-truth"], "--command-truth"),  # the ring's IDM commands every step anyway
])
def test_options_that_would_be_ignored_are_refused(capsys, tmp_path, no_sumo, argv, option):
    line = _one_line(capsys, ["run", "paper-IV", *argv, "--out", str(tmp_path / "o")])
    assert line.startswith(f"sumo-attacks: error: {option}: ")


def test_attach_command_truth_needs_the_own_model():
    from sumo_attacks.run.plan_keywords import make_plan

    with pytest.raises(ConfigError) as exc:
        make_plan("truth", None, "fraction:0.1", [(1, 2)], None, follow_model="idm", command_truth=True)
    assert exc.value.field == "command_truth"


@pytest.mark.parametrize(("argv", "option"), [
    (["--run-timeout", "-1"], "--run-timeout"), (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler"),
])
def test_sweep_dry_run_checks_the_options(capsys, tmp_path, argv, option):
    line = _one_line(capsys, ["sweep", "dpda-delay", "--out", str(tmp_path / "o"), "--dry-run", *argv])
    assert line.startswith(f"sumo-attacks: error: {option}: ")


def test_study_detection_net_seed_is_checked(capsys, tmp_path):
    line = _one_line(capsys, ["study", "detection", "--out", str(tmp_path / "o"), "--net-seed", "-1"])
    assert line.startswith("sumo-attacks: error: --net-seed: -1") and not (tmp_path / "o").exists()


def test_beyond_report_only_on_a_folder_without_runs(capsys, tmp_path):
    line = _one_line(capsys, ["beyond", "--out", str(tmp_path), "--report-only"])
    assert "holds no runs/ folder" in line and list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- plot

def _results(tmp_path: Path, meta: bytes | None = None) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({"run_id": ["a", "b", "c", "d"], "status": ["ok"] * 4, "delay_s": [1.0, 2.0, 1.0, 2.0],
                      "attack": ["dpda", "dpda", "ma", "ma"], "collided": [False, True, False, True]})
    meta = meta if meta is not None else json.dumps({"sweep": "t", "swept": ["delay_s", "attack"]}).encode()
    path = tmp_path / "results.parquet"
    pq.write_table(table.replace_schema_metadata({b"sumo_attacks": meta}), path)
    return path


@pytest.mark.parametrize(("meta", "words"), [(b"{not json", "metadata: not valid JSON"),
                                             (b'{"swept": 5}', "metadata: expected an object")])
def test_plot_of_a_table_with_foreign_metadata(capsys, tmp_path, meta, words):
    path = _results(tmp_path, meta)
    line = _one_line(capsys, ["plot", str(path), "--kind", "curve", "--out", str(tmp_path / "p.png")])
    assert f"{path}: {words}" in line


@pytest.mark.parametrize(("extra", "option"), [
    (["--kind", "heatmap", "--facet", "attack"], "--facet"),  # only a curve has panels
    (["--kind", "heatmap", "--x", "delay_s", "--y", "delay_s"], "--y"),
    (["--kind", "curve", "--x", "delay_s", "--facet", "delay_s"], "--facet"),
    (["--kind", "curve", "--value", "attack"], "--value"),  # a text column: drawn as nothing
])
def test_plot_options_that_draw_nonsense_are_refused(capsys, tmp_path, extra, option):
    line = _one_line(capsys, ["plot", str(_results(tmp_path)), *extra, "--out", str(tmp_path / "p.png")])
    assert line.startswith(f"sumo-attacks: error: {option}: ") and not (tmp_path / "p.png").exists()


# --------------------------------------------------------------------------- tracebacks before

def test_rerun_of_a_run_json_nested_too_deep(capsys, tmp_path):
    (tmp_path / "run.json").write_text("[" * 100_000 + "]" * 100_000)
    line = _one_line(capsys, ["rerun", str(tmp_path), "--out", str(tmp_path / "again")])
    assert line.endswith("run.json: not valid JSON (nested too deep)")


def test_detect_of_a_log_line_nested_too_deep(capsys, tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "traceGroundTruthJSON-0.json").write_text('{"type": 4, "messageID": 1}\n')
    (logs / "traceJSON-1-1-A0-0-0.json").write_text("[" * 100_000 + "\n")
    line = _one_line(capsys, ["detect", str(logs), "--out", str(tmp_path / "o")])
    assert "traceJSON-1-1-A0-0-0.json: line 1: not a JSON object (nested too deep)" in line


@pytest.mark.parametrize("settings", [None, "paper-IV", {"scenario": "paper-IV", 5: 1}, {"scenario": "paper-IV", None: 1}])
def test_api_load_refuses_settings_that_are_no_mapping_of_names(settings):
    from sumo_attacks import api

    with pytest.raises(ConfigError):  # before: TypeError, ValueError, AttributeError
        api.load(settings)


def test_an_attack_parameter_name_that_is_no_string():
    from sumo_attacks.attacks import build_attack

    with pytest.raises(ConfigError):  # before: AttributeError ('int' object has no attribute 'lower')
        build_attack("ba", {1: 2})


# --------------------------------------------------------------------------- the message itself

def test_an_echoed_huge_option_is_cut_in_the_middle(capsys, tmp_path, no_sumo):
    ids = ",".join(str(i) for i in range(1, 10_001))
    line = _one_line(capsys, ["run", "paper-IV", "--attack", "dpda", "--targets", f"ids:{ids}", "--out", str(tmp_path / "o")])
    assert len(line) < 1100 and "characters left out" in line and line.endswith("vehicle 11 does not exist (the fleet has vehicles 1..10)")


def test_debug_after_the_command_shows_the_traceback(capsys, tmp_path):
    assert _main(["run", "paper-IV", "--attack", "nope", "--out", str(tmp_path / "o"), "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and "unknown attack 'nope'" in err and "unrecognized arguments" not in err


def test_a_scenario_file_with_a_byte_order_mark_loads(tmp_path):
    from sumo_attacks.core.resources import scenarios_dir
    from sumo_attacks.run.scenario import load_scenario

    text = (scenarios_dir() / "paper-IV.toml").read_text(encoding="utf-8")
    (tmp_path / "bom.toml").write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_scenario(str(tmp_path / "bom.toml")).to_dict() == load_scenario("paper-IV").to_dict()
