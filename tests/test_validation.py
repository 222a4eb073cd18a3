"""Every input is validated before SUMO starts: one line `sumo-attacks: error: SOURCE: FIELD:
PROBLEM`, exit code 2, no traceback (`--debug` shows one); and SUMO's own failures (a malformed
net, a vehicle that vanishes) come out as clear errors, not tracebacks."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import pytest

from sumo_attacks.attacks import build_attack
from sumo_attacks.attacks.base import MAX_VEHICLES_PARAM, Attack, param
from sumo_attacks.cli import main
from sumo_attacks.commands.options import parse_sets
from sumo_attacks.core.schedule import parse_window
from sumo_attacks.core.targets import parse_ring_targets
from sumo_attacks.run.scenario import MAX_DURATION_S, apply_overrides, load_scenario
from sumo_attacks.core.errors import ConfigError, SumoAttacksError


@pytest.fixture
def no_sumo(monkeypatch):
    """Reaching the runner means validation let bad input through: fail loudly instead of running."""
    import sumo_attacks.run.runner as runner

    def refuse(*args, **kwargs):
        raise AssertionError("bad input reached the runner (SUMO would start)")

    monkeypatch.setattr(runner, "run_scenario", refuse)


def _main(argv: list[str]) -> int:
    """main's exit code; argparse usage errors may leave through SystemExit(2) instead."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 2


def _one_line_error(capsys, argv: list[str], code: int = 2) -> str:
    assert _main(argv) == code
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("sumo-attacks: error: ") or lines[0].startswith("sumo-attacks run: error: ")
    assert "Traceback" not in captured.err
    return lines[0]


# --------------------------------------------------------------------------- scenario files

SCENARIO_CASES = [
    # (replacement in paper-IV.toml, field named in the error, words of the problem)
    (("length_m = 300.0", "length_m = nan"), "ring.length_m", "finite"),
    (("length_m = 300.0", "length_m = inf"), "ring.length_m", "finite"),
    (("length_m = 300.0", "length_m = -inf"), "ring.length_m", "finite"),
    (("lane_speed_mps = 50.0", "lane_speed_mps = nan"), "ring.lane_speed_mps", "finite"),
    (("lane_speed_mps = 50.0", "lane_speed_mps = true"), "ring.lane_speed_mps", "number"),
    (("lanes = 1", "lanes = true"), "ring.lanes", "whole number"),
    (("lanes = 1", "lanes = 0"), "ring.lanes", "[1, 8]"),
    (("vehicles = 10", "vehicles = 9.5"), "fleet.vehicles", "whole number"),
    (("vehicles = 10", "vehicles = 10.0"), "fleet.vehicles", "whole number"),
    (("vehicles = 10", 'vehicles = "10"'), "fleet.vehicles", "whole number"),
    (("initial_gap_m = 25.0", "initial_gap_m = nan"), "fleet.initial_gap_m", "finite"),
    (("initial_gap_m = 25.0", "initial_gap_m = -1.0"), "fleet.initial_gap_m", ">= 0"),
    (("acc_vehicles = [1, 3, 5, 6, 7]", "acc_vehicles = [true]"), "fleet.acc_vehicles", "whole number"),
    (("acc_vehicles = [1, 3, 5, 6, 7]", "acc_vehicles = 1"), "fleet.acc_vehicles", "list"),
    (("targets = [1, 5, 6]", 'targets = ["1"]'), "attack.targets", "whole number"),
    (("targets = [1, 5, 6]", "targets = [1.0]"), "attack.targets", "whole number"),
    (("targets = [1, 5, 6]", "targets = [1, 1]"), "attack.targets", "twice"),
    (("targets = [1, 5, 6]", "targets = [0]"), "attack.targets", "does not exist"),
    (("window_s = [60.0, 90.0]", "window_s = [nan, 90.0]"), "attack.window_s", "finite"),
    (("window_s = [60.0, 90.0]", "window_s = [60.0, inf]"), "attack.window_s", "finite"),
    (("window_s = [60.0, 90.0]", "window_s = [60.0]"), "attack.window_s", "[start_s, end_s]"),
    (("window_s = [60.0, 90.0]", "window_s = [-1.0, 90.0]"), "attack.window_s", ">= 0"),
    (('name = "none"', 'name = 3'), "attack.name", "string"),
    (('name = "paper-IV"', 'name = ""'), "scenario.name", "non-empty"),
    (('name = "paper-IV"', 'name = "   "'), "scenario.name", "non-empty"),
    (('name = "paper-IV"', "name = 4"), "scenario.name", "string"),
    (("duration_s = 120.0", "duration_s = nan"), "simulation.duration_s", "finite"),
    (("duration_s = 120.0", "duration_s = 0.0"), "simulation.duration_s", "positive"),
    (("duration_s = 120.0", "duration_s = 1e300"), "simulation.duration_s", "at most"),
    (("step_length_s = 0.033", "step_length_s = inf"), "simulation.step_length_s", "finite"),
    (("seed = 42", "seed = -1"), "simulation.seed", "whole number in"),
    (("seed = 42", "seed = 4.2"), "simulation.seed", "whole number"),
    (("seed = 42", "seed = 4294967296"), "simulation.seed", "whole number in"),
    (("speed_mode = 0", "speed_mode = false"), "simulation.speed_mode", "whole number"),
    (("emergency_decel_mps2 = 9.0", "emergency_decel_mps2 = -9.0"), "simulation.emergency_decel_mps2", "positive"),
    (("lookahead_m = 1000.0", "lookahead_m = nan"), "simulation.lookahead_m", "finite"),
    (("pre = [30.0, 60.0]", "pre = [30.0, nan]"), "phases.pre", "finite"),
    (("pre = [30.0, 60.0]", "pre = 30.0"), "phases.pre", "[start_s, end_s]"),
    (("pre = [30.0, 60.0]", 'pre = ["30", "60"]'), "phases.pre", "number"),
    (("lanes = 1", "lanes = 1\nwidth_m = 3.0"), "ring.width_m", "unknown key"),
    (("seed = 42", "seed = 42\nsed = 4"), "simulation.sed", "unknown key"),
    (("[attack.params]", "[attack.params]\ndelay_s = 6.0"), "attack.params.delay_s", "unknown parameter"),
    (("[ring]", "[ring]\n[extra]\nx = 1\n[ring2]"), "extra", "unknown section"),
    (('description = "Adjacent attacks (vehicles 5 and 6)"', "description = {a = 1}"), "scenario.description", "string"),
]


@pytest.mark.parametrize(("replacement", "field", "words"), SCENARIO_CASES, ids=[c[1] + ":" + c[0][1][:24] for c in SCENARIO_CASES])
def test_scenario_file_errors_name_file_and_field(scenario_file, capsys, tmp_path, no_sumo, replacement, field, words):
    path = scenario_file("paper-IV", replacement)
    out = tmp_path / "out"
    line = _one_line_error(capsys, ["run", str(path), "--out", str(out)])
    assert f"{path}: {field}: " in line
    assert words in line
    assert not out.exists()  # refused before anything was written or started


@pytest.mark.parametrize("missing", ["vehicles = 10\n", "initial_gap_m = 25.0      # bumper to bumper; 10 x (25 m + 5 m) = 300 m\n"])
def test_missing_required_key(scenario_file, capsys, tmp_path, no_sumo, missing):
    path = scenario_file("paper-IV", (missing, ""))
    line = _one_line_error(capsys, ["run", str(path), "--out", str(tmp_path / "out")])
    assert f"fleet.{missing.split(' =')[0]}: missing" in line


def test_scenario_file_not_utf8_is_one_line(bundled_scenario_text, capsys, tmp_path, no_sumo):
    path = tmp_path / "latin1.toml"
    path.write_bytes(bundled_scenario_text("paper-IV").replace("Adjacent", "Adj\u00e9cent").encode("latin-1"))
    line = _one_line_error(capsys, ["run", str(path), "--out", str(tmp_path / "out")])
    assert str(path) in line and "cannot be read" in line


def test_duration_bound_is_what_the_message_says():
    ok = load_scenario("paper-IV", {"simulation.duration_s": MAX_DURATION_S})
    assert ok.simulation.duration_s == MAX_DURATION_S
    with pytest.raises(ConfigError) as info:
        load_scenario("paper-IV", {"simulation.duration_s": MAX_DURATION_S * 1.01})
    assert info.value.field == "simulation.duration_s"


# --------------------------------------------------------------------------- attack parameters

ATTACK_CASES = [
    ("dpda", {"delay_s": -1.0}, "delay_s", ">= 0"),
    ("dpda", {"delay_s": -0.001}, "delay_s", ">= 0"),
    ("dpda", {"delay_s": math.nan}, "delay_s", "finite"),
    ("dpda", {"delay_s": math.inf}, "delay_s", "finite"),
    ("dpda", {"delay_s": True}, "delay_s", "expected float"),
    ("dpda", {"delay_s": "6"}, "delay_s", "expected float"),
    ("ma", {"delay_s": -9.0}, "delay_s", ">= 0"),
    ("ma", {"source_offset": 1.5}, "source_offset", "expected int"),
    ("ma", {"source_offset": 1.0}, "source_offset", "expected int"),
    ("ba", {"include_lengths": 1}, "include_lengths", "expected bool"),
    ("ba", {"include_lengths": "true"}, "include_lengths", "expected bool"),
    ("ba", {"hidden": 1.5}, "hidden", "expected int"),
    ("ba", {"hidden": True}, "hidden", "expected int"),
    ("ba", {"hidden": -1}, "hidden", ">= 0"),
    ("ba", {"hidden": MAX_VEHICLES_PARAM + 1}, "hidden", f"<= {MAX_VEHICLES_PARAM}"),
    ("ba", {"max_gap_m": math.nan}, "max_gap_m", "finite"),
    ("pa", {"source_offset": 0}, "source_offset", ">= 1"),
    ("pa", {"source_offset": 10**9}, "source_offset", f"<= {MAX_VEHICLES_PARAM}"),
    ("ava", {"k": math.nan}, "k", "finite"),
    ("ava", {"omega_radps": -math.inf}, "omega_radps", "finite"),
    ("ava", {"form": "tan"}, "form", "1+ksin"),
    ("ava", {"form": 1}, "form", "expected str"),
    ("fa", {"mode": "freeze"}, "mode", "equation"),
    ("none", {"delay_s": 6}, "delay_s", "unknown parameter"),
]


@pytest.mark.parametrize(("attack", "params", "field", "words"), ATTACK_CASES)
def test_attack_parameters_are_checked(attack, params, field, words):
    with pytest.raises(ConfigError) as info:
        build_attack(attack, params)
    assert info.value.field == field
    assert words in info.value.problem


def test_int_given_for_a_float_parameter_is_accepted_as_float():
    attack = build_attack("dpda", {"delay_s": 6})
    assert attack.delay_s == 6.0 and isinstance(attack.delay_s, float)


def test_maximum_metadata_is_enforced():
    @dataclass(frozen=True)
    class Bounded(Attack):  # not registered: only the field checks of the base class are under test
        name = "bounded-test-only"
        share: float = param(0.5, "", "a probability", minimum=0.0, maximum=1.0)

    assert Bounded(1.0).share == 1.0
    with pytest.raises(ConfigError) as info:
        Bounded(1.5)
    assert info.value.field == "share" and "<= 1" in info.value.problem


@pytest.mark.parametrize(
    ("sets", "field", "words"),
    [
        (["delay_s=nan"], "attack.params.delay_s", "finite"),
        (["delay_s=inf"], "attack.params.delay_s", "finite"),
        (["delay_s=-6"], "attack.params.delay_s", ">= 0"),
        (["delay_s=six"], "attack.params.delay_s", "expected float"),
        (["delay_s=[6]"], "attack.params.delay_s", "expected float"),
        (["delay_s=true"], "attack.params.delay_s", "expected float"),
    ],
)
def test_attack_parameters_on_the_command_line(capsys, tmp_path, no_sumo, sets, field, words):
    argv = ["run", "paper-IV", "--attack", "dpda"] + [x for s in sets for x in ("--set", s)]
    line = _one_line_error(capsys, argv + ["--out", str(tmp_path / "out")])
    # the bundled scenario by name and the option as typed (not the installed path and the internal field)
    assert "error: paper-IV: --set delay_s=" in line and words in line and ".toml" not in line and field not in line


@pytest.mark.parametrize(
    ("attack", "sets", "field"),
    [
        ("ba", ["hidden=10"], "attack.params.hidden"),  # 11 vehicles ahead on a 10-vehicle ring
        ("pa", ["source_offset=10"], "attack.params.source_offset"),
        ("ma", ["source_offset=12"], "attack.params.source_offset"),
    ],
)
def test_leader_chain_deeper_than_the_fleet_is_refused(capsys, tmp_path, no_sumo, attack, sets, field):
    argv = ["run", "paper-IV", "--attack", attack] + [x for s in sets for x in ("--set", s)]
    line = _one_line_error(capsys, argv + ["--out", str(tmp_path / "out")])
    assert f"error: paper-IV: --set {sets[0]}: " in line and "the fleet has 10" in line


def test_leader_chain_as_deep_as_the_fleet_is_accepted():
    sc = load_scenario("paper-IV", {"attack.name": "ba", "hidden": 9})
    assert sc.attack.params_dict == {"hidden": 9}


# --------------------------------------------------------------------------- --set, --window, --targets, --seed


@pytest.mark.parametrize("item", ["delay_s", "=6", ".x=3", "simulation.=3", "simulation..seed=3", " . =1"])
def test_set_syntax(item):
    with pytest.raises(ConfigError) as info:
        apply_overrides({}, parse_sets([item]))
    assert info.value.source == "--set"


@pytest.mark.parametrize(
    ("sets", "field", "words"),
    [
        (["simulation.seed=abc"], "simulation.seed", "whole number"),
        (["simulation.seed=1.5"], "simulation.seed", "whole number"),
        (["simulation.seed=true"], "simulation.seed", "whole number"),
        (["simulation.duration_s=nan"], "simulation.duration_s", "finite"),
        (["simulation.duration_s=-inf"], "simulation.duration_s", "finite"),
        (["ring.lanes=2.0"], "ring.lanes", "whole number"),
        (["fleet.vehicles=[1]"], "fleet.vehicles", "whole number"),
        (["simulation.foo=1"], "simulation.foo", "unknown key"),
        (["attack.targets=[1, 99]"], "attack.targets", "does not exist"),
    ],
)
def test_ill_typed_set_values(capsys, tmp_path, no_sumo, sets, field, words):
    argv = ["run", "paper-IV"] + [x for s in sets for x in ("--set", s)]
    line = _one_line_error(capsys, argv + ["--out", str(tmp_path / "out")])
    from sumo_attacks.run.scenario import option_text

    assert f"error: paper-IV: {option_text(field)}" in line and words in line  # attack.targets: --targets ids:1,99


def test_set_through_a_value_is_refused(capsys, tmp_path, no_sumo):
    line = _one_line_error(capsys, ["run", "paper-IV", "--set", "simulation.seed.x=1", "--out", str(tmp_path / "o")])
    assert "--set: simulation.seed.x:" in line


@pytest.mark.parametrize("text", ["60", "60:", ":90", "a:b", "nan:90", "60:inf", "60:1e999", "1_0:90", "60:9_0",
                                  "\u0666\u0660:90", "60:90:120", "0x10:90", "60 90"])
def test_window_syntax(text):
    with pytest.raises(ConfigError) as info:
        parse_window(text)
    assert info.value.source == "--window"


@pytest.mark.parametrize(("text", "expected"), [("60:90", [60.0, 90.0]), (" 60.5 : 90 ", [60.5, 90.0]), ("1e1:2e1", [10.0, 20.0])])
def test_window_accepts_plain_numbers(text, expected):
    assert parse_window(text) == expected


@pytest.mark.parametrize(("window", "words"), [("90:60", "start_s < end_s"), ("60:60", "start_s < end_s"),
                                               ("60:500", "ends after the run's 120 s"), ("--window=-5:60", ">= 0")])
def test_window_against_the_scenario(capsys, tmp_path, no_sumo, window, words):
    option = [window] if window.startswith("--") else ["--window", window]
    line = _one_line_error(capsys, ["run", "paper-IV", *option, "--out", str(tmp_path / "out")])
    assert "error: paper-IV: --window " in line and words in line


@pytest.mark.parametrize("text", ["ids:", "ids:a", "ids:1,,2", "ids:1.0", "ids:+1", "ids:1_0", "ids:\u0661", "ids:-1",
                                  "1,5", "type:x", "IDS:1", "ids:0x1"])
def test_ring_targets_syntax(text):
    with pytest.raises(ConfigError) as info:
        parse_ring_targets(text)
    assert info.value.source == "--targets"


def test_ring_targets_plain_numbers():
    assert parse_ring_targets("ids:1,5,6") == [1, 5, 6]
    assert parse_ring_targets("ids: 1, 5") == [1, 5]


@pytest.mark.parametrize(("targets", "words"), [("ids:0", "vehicle 0 does not exist"), ("ids:11", "vehicle 11 does not exist"),
                                                ("ids:5,5", "listed twice")])
def test_ring_targets_against_the_fleet(capsys, tmp_path, no_sumo, targets, words):
    line = _one_line_error(capsys, ["run", "paper-IV", "--targets", targets, "--out", str(tmp_path / "out")])
    assert f"error: paper-IV: --targets {targets}: " in line and words in line


@pytest.mark.parametrize(("seed", "code"), [("-1", 2), ("2147483648", 2), ("1.5", 2), ("x", 2)])
def test_seed_option(capsys, tmp_path, no_sumo, seed, code):
    line = _one_line_error(capsys, ["run", "paper-IV", "--seed", seed, "--out", str(tmp_path / "out")], code)
    assert "seed" in line


def test_unknown_attack_and_unknown_scenario(capsys, tmp_path, no_sumo):
    line = _one_line_error(capsys, ["run", "paper-IV", "--attack", "nope", "--out", str(tmp_path / "o")])
    assert "error: paper-IV: --attack nope: unknown attack 'nope'" in line
    line = _one_line_error(capsys, ["run", str(tmp_path / "absent.toml"), "--out", str(tmp_path / "o")])
    assert "absent.toml" in line and "not found" in line


def test_out_that_is_a_file_is_refused(capsys, tmp_path):
    target = tmp_path / "file"
    target.write_text("mine")
    line = _one_line_error(capsys, ["run", "paper-IV", "--out", str(target)])
    assert "--out" in line and "not a folder" in line
    assert target.read_text() == "mine"


# --------------------------------------------------------------------------- --debug


def test_debug_shows_a_traceback_and_the_default_does_not(capsys, tmp_path, no_sumo):
    argv = ["run", "paper-IV", "--set", "delay_s=nan", "--attack", "dpda", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    plain = capsys.readouterr().err
    assert "Traceback" not in plain and len(plain.strip().splitlines()) == 1
    assert main(["--debug", *argv]) == 2
    debug = capsys.readouterr().err
    assert "Traceback (most recent call last)" in debug
    assert "ConfigError" in debug
    assert debug.strip().splitlines()[-1] == plain.strip()  # the same one-line message closes it


# --------------------------------------------------------------------------- SUMO failures

BROKEN_NET = '<net version="1.20">\n  <edge id="e0" from="a" to="b">\n    <lane id="e0_0" index="0" speed="13.9" length="100" shape="0,0 100,0"/>\n'


def _broken_sumocfg(folder: Path) -> Path:
    (folder / "broken.net.xml").write_text(BROKEN_NET, encoding="utf-8")
    (folder / "r.rou.xml").write_text('<routes>\n  <vehicle id="v1" depart="0"><route edges="e0"/></vehicle>\n</routes>\n',
                                      encoding="utf-8")
    cfg = folder / "c.sumocfg"
    cfg.write_text('<configuration>\n  <input>\n    <net-file value="broken.net.xml"/>\n    <route-files value="r.rou.xml"/>\n'
                   '  </input>\n  <time><end value="10"/></time>\n</configuration>\n', encoding="utf-8")
    return cfg


#: in a fresh process (a failed traci start would otherwise leak into the tests that follow):
#: start SUMO on a broken net, report the error, then start a good simulation in the same process
START_TWICE = """
import json, sys
from sumo_attacks.core.errors import ConfigError, SimulationError
from sumo_attacks.sumo.session import SumoSession
backend, broken, routes, good_net, good_routes = sys.argv[1:6]
report = {}
session = SumoSession(backend=backend)
try:
    session.start(["--net-file", broken, "--route-files", routes])
    report["first"] = "started"
except (ConfigError, SimulationError) as exc:
    report["first"] = type(exc).__name__ + ": " + str(exc)
again = SumoSession(backend=backend)
try:
    again.start(["--net-file", good_net, "--route-files", good_routes, "--end", "5"])
    while again.time_s < 4.999:
        again.step()
    report["second"] = "ran to %.1f s" % again.time_s
    again.close()
except SimulationError as exc:
    report["second"] = "SimulationError: " + str(exc)
print("REPORT " + json.dumps(report))
"""


def _start_twice(tmp_path: Path, backend: str) -> dict:
    import json
    import subprocess
    import sys

    from sumo_attacks.core.resources import bundled_network_path

    _broken_sumocfg(tmp_path)
    good_routes = tmp_path / "good.rou.xml"
    good_routes.write_text('<routes>\n  <vehicle id="v1" depart="0"><route edges="e0 e1"/></vehicle>\n</routes>\n',
                           encoding="utf-8")
    net = bundled_network_path("ring300.net.xml")
    proc = subprocess.run(
        [sys.executable, "-c", START_TWICE, backend, str(tmp_path / "broken.net.xml"), str(tmp_path / "r.rou.xml"),
         str(net), str(good_routes)],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("REPORT ")]
    assert proc.returncode == 0 and lines, proc.stderr
    return json.loads(lines[-1][len("REPORT "):])


@pytest.mark.sumo
@pytest.mark.parametrize("backend", ["libsumo", "traci"])
def test_malformed_net_is_bad_input_naming_the_file_and_where(tmp_path, backend):
    """SUMO's own error (sumo/start_messages.py): the net file it names, the line and column, its words."""
    first = _start_twice(tmp_path, backend)["first"]
    assert first.startswith(f"ConfigError: {tmp_path / 'broken.net.xml'}: line 5, column 1: SUMO refused it: ")
    assert "input ended before all started tags were ended" in first and "\n" not in first


@pytest.mark.sumo
@pytest.mark.parametrize(
    "backend",
    ["libsumo", "traci"],
)
def test_a_failed_start_does_not_spoil_the_next_run(tmp_path, backend):
    """In-process sweeps: one run's SUMO failing to start must not take the next run down."""
    report = _start_twice(tmp_path, backend)
    assert report["first"].startswith("ConfigError")
    assert report["second"] == "ran to 5.0 s"


@pytest.mark.sumo
@pytest.mark.parametrize("backend", ["libsumo", "traci"])
def test_malformed_net_through_the_cli_is_one_line(tmp_path, backend):
    import subprocess
    import sys

    cfg = _broken_sumocfg(tmp_path)
    out = tmp_path / "out"
    argv = ["run", "--sumocfg", str(cfg), "--attack", "dpda", "--targets", "ids:v1", "--window", "1:5",
            "--backend", backend, "--out", str(out)]
    proc = subprocess.run([sys.executable, "-m", "sumo_attacks", *argv], capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 2
    # one line in all: SUMO's own lines are held back and read (before: its 3 lines, then ours)
    assert proc.stderr.splitlines() == [proc.stderr.strip()], proc.stderr
    assert proc.stderr.startswith(f"sumo-attacks: error: {tmp_path / 'broken.net.xml'}: line 5, column 1: SUMO refused it: ")
    assert not out.exists()  # the folder the run made is gone with it
    # a folder that was there before stays, with what it held
    out.mkdir()
    (out / "mine.txt").write_text("kept")
    proc = subprocess.run([sys.executable, "-m", "sumo_attacks", *argv], capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 2 and sorted(p.name for p in out.iterdir()) == ["mine.txt"]


class _Remover:
    """An extra controller that removes a vehicle from the running simulation at `at_s`."""

    def __init__(self, vehicle_id: str, at_s: float, forget_first: bool):
        self.vehicle_id, self.at_s, self.forget_first = vehicle_id, at_s, forget_first
        self.removed_at_s: float | None = None

    def after_step(self, session) -> None:
        if self.removed_at_s is None and session.time_s >= self.at_s:
            if self.forget_first:
                session.forget(self.vehicle_id)
            session._api.vehicle.remove(self.vehicle_id)  # the session offers no removal of its own
            self.removed_at_s = session.time_s



@pytest.mark.sumo
@pytest.mark.parametrize(
    ("backend", "forget_first"),
    [
        ("libsumo", False),
        ("libsumo", True),
        ("traci", False),
        ("traci", True),
    ],
)
def test_target_vanishing_mid_attack_is_not_a_traceback(tmp_path, backend, forget_first):
    """Target 5 removed in the middle of the attack window: the run ends or fails with a clear error."""
    from sumo_attacks.run.runner import run_scenario

    sc = load_scenario("paper-IV", {"attack.name": "dpda", "simulation.duration_s": 100, "phases.post": [90.0, 100.0]})
    remover = _Remover("5", 75.0, forget_first)
    out = tmp_path / "out"
    try:
        result = run_scenario(sc, out, backend=backend, extra_controllers=[remover])
    except SumoAttacksError as exc:
        message = str(exc)
        assert message and "\n" not in message
        assert not (out / "run.json").exists()
    else:
        assert (out / "run.json").is_file()
        from sumo_attacks.sumo.fcd import iter_fcd

        after = [s for s in iter_fcd(out / "fcd.csv") if s.vehicle_id == "5" and s.time_s > remover.removed_at_s + 1.0]
        assert after == []  # it really vanished
        assert len(result.metrics) == 3
    assert remover.removed_at_s is not None


@pytest.mark.sumo
def test_lookahead_is_validated_before_sumo_starts(tmp_path, capsys):
    cfg = _broken_sumocfg(tmp_path)  # if SUMO starts at all it fails with exit 1, not 2
    argv = ["run", "--sumocfg", str(cfg), "--attack", "dpda", "--targets", "ids:v1", "--window", "1:5",
            "--lookahead=nan", "--out", str(tmp_path / "out")]
    line = _one_line_error(capsys, argv, code=2)
    assert "--lookahead" in line


# --------------------------------------------------------------------------- sweep files

SWEEP_CASES = [
    ('[grid]\ndelay_s = [nan]', "grid.delay_s", "finite"),
    ('[grid]\ndelay_s = [6.0, inf]', "grid.delay_s", "finite"),
    ('[grid]\ndelay_s = [-1.0]', "grid.delay_s", ">= 0"),
    ('[grid]\ndelay_s = 6', "grid.delay_s", "list"),
    ('[grid]\nsimulation.seed = [1.5]', "grid.simulation.seed", "whole number"),
    ('[sample]\nn = 3\nseed = 1\n[sample.params]\ndelay_s = { low = nan, high = 3 }', "sample.params.delay_s.low", "finite"),
    ('[sample]\nn = true\nseed = 1\n[sample.params]\ndelay_s = { low = 1, high = 3 }', "sample.n", "whole number"),
    ('[sample]\nn = 2.5\nseed = 1\n[sample.params]\ndelay_s = { low = 1, high = 3 }', "sample.n", "whole number"),
    ('[bogus]\nx = 1', "bogus", "unknown table"),
    ('[output]\nfcd = "maybe"', "output.fcd", "keep"),
]


@pytest.mark.parametrize(("tail", "field", "words"), SWEEP_CASES)
def test_sweep_file_errors_name_file_and_field(tmp_path, capsys, tail, field, words):
    study = tmp_path / "study.toml"
    study.write_text('[base]\nscenario = "paper-IV"\nattack = "dpda"\n' + tail + "\n", encoding="utf-8")
    out = tmp_path / "out"
    line = _one_line_error(capsys, ["sweep", str(study), "--out", str(out), "--dry-run"])
    assert f"study.toml: {field}" in line and words in line
    assert not (out / "runs").exists()


def test_sweep_boolean_for_a_bool_parameter_only(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text('[base]\nscenario = "paper-IV"\nattack = "ba"\n[grid]\ninclude_lengths = [1]\n', encoding="utf-8")
    line = _one_line_error(capsys, ["sweep", str(study), "--out", str(tmp_path / "o"), "--dry-run"])
    assert "grid.include_lengths" in line and "expected bool" in line


def test_sweep_backend_is_validated(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text('[base]\nscenario = "paper-IV"\nbackend = "gpu"\n', encoding="utf-8")
    line = _one_line_error(capsys, ["sweep", str(study), "--out", str(tmp_path / "o"), "--dry-run"])
    assert "backend" in line
