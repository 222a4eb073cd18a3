"""The CLI a person meets: each message reads as written (no SUMO is started)."""

from __future__ import annotations

import io
import logging

import pytest

from sumo_attacks.attacks import build_attack
from sumo_attacks.campaigns.progress import show_progress
from sumo_attacks.cli import main
from sumo_attacks.core.errors import did_you_mean
from sumo_attacks.run.config import from_settings
from sumo_attacks.run.scenario import load_scenario


def error_line(capsys, argv) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_window_after_the_run_names_the_scenario_and_the_option(capsys, tmp_path):
    line = error_line(capsys, ["run", "paper-IV", "--window", "100:200", "--out", str(tmp_path / "o")])
    assert line == "sumo-attacks: error: paper-IV: --window 100:200 ends after the run's 120 s"


def test_unknown_attack_did_you_mean(capsys, tmp_path):
    line = error_line(capsys, ["run", "paper-IV", "--attack", "dpad", "--out", str(tmp_path / "o")])
    assert line.startswith("sumo-attacks: error: paper-IV: --attack dpad: unknown attack 'dpad' (did you mean dpda?) (registered: ")


def test_unknown_scenario_did_you_mean(capsys, tmp_path):
    line = error_line(capsys, ["run", "papr-IV", "--out", str(tmp_path / "o")])
    assert line == ("sumo-attacks: error: scenario: papr-IV: unknown scenario (did you mean paper-IV?) "
                    "(bundled: paper-I, paper-II, paper-III, paper-IV, platoon-cacc; or give a path to a .toml file)")


def test_unknown_parameter_did_you_mean(capsys, tmp_path):
    line = error_line(capsys, ["run", "paper-IV", "--attack", "dpda", "--set", "delay=6", "--out", str(tmp_path / "o")])
    assert line == ("sumo-attacks: error: paper-IV: --set delay=6: unknown parameter of attack 'dpda' "
                    "(did you mean delay_s?) (its parameters: delay_s)")


def test_did_you_mean_only_for_a_near_miss():
    assert did_you_mean("dpad", ["dpda", "pa"]) == " (did you mean dpda?)"
    assert did_you_mean("teleport", ["dpda", "pa"]) == ""


@pytest.mark.parametrize("typed", ["DPDA", "Dpda", "dpda"])
def test_attack_names_in_any_case(typed):
    config = from_settings({"scenario": "paper-IV", "attack": typed, "delay_s": 6.0})
    assert config.plan.attack == "dpda" and config.scenario.attack.name == "dpda"
    assert config.scenario.to_dict()["attack"]["name"] == "dpda"  # run.json records the registered name
    assert build_attack(typed, {"delay_s": 6.0}).name == "dpda"


def test_a_delay_longer_than_the_elapsed_time_warns(caplog):
    with caplog.at_level(logging.WARNING, logger="sumo_attacks.run.scenario"):
        load_scenario("paper-IV", {"attack.name": "dpda", "delay_s": 70.0})
    assert [r.getMessage() for r in caplog.records] == [
        "paper-IV: --set delay_s=70 is longer than the 60 s elapsed at the attack's onset; until 70 s the attacked "
        "vehicles receive the oldest data recorded"]
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="sumo_attacks.run.scenario"):
        load_scenario("paper-IV", {"attack.name": "dpda", "delay_s": 9.0})
    assert caplog.records == []


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bars_only_on_a_terminal():
    assert show_progress(True, _Tty()) is True
    assert show_progress(True, io.StringIO()) is False  # a file or a pipe
    assert show_progress(False, _Tty()) is False  # --no-progress


def test_report_only_on_a_folder_without_runs(capsys, tmp_path):
    line = error_line(capsys, ["reproduce", "--out", str(tmp_path), "--report-only"])
    assert line == f"sumo-attacks: error: --out: {tmp_path}: holds no runs/ folder of a reproduction"


def test_the_cli_warns_on_the_stderr_of_each_call(monkeypatch):
    """Each call of main() writes the package's warnings to the stderr of that call, also where the
    caller's logging has handlers of its own (pytest's here), and leaves logging as it found it."""
    from sumo_attacks.cli import _messages_to_stderr

    package = logging.getLogger("sumo_attacks")
    before = (list(package.handlers), package.level, package.propagate, logging.getLogger().level)
    for n in range(2):
        err = io.StringIO()
        monkeypatch.setattr("sys.stderr", err)
        with _messages_to_stderr(debug=False):
            logging.getLogger("sumo_attacks.run.sources").warning("thinned %d", n)
            logging.getLogger("sumo_attacks.run.sources").info("not shown")
        assert err.getvalue() == f"WARNING: thinned {n}\n"
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    with _messages_to_stderr(debug=True):
        logging.getLogger("sumo_attacks.run.sources").debug("shown")
    assert err.getvalue() == "DEBUG: shown\n"
    assert (list(package.handlers), package.level, package.propagate, logging.getLogger().level) == before


def test_an_attack_with_no_targets_warns_and_a_baseline_does_not(caplog):
    """Before, a ring run with `attack.targets = []` attacked nothing without a word."""
    with caplog.at_level(logging.WARNING, logger="sumo_attacks.run.scenario"):
        load_scenario("paper-IV", {"attack.name": "ba", "attack.targets": []})
        load_scenario("paper-IV", {"attack.name": "none", "attack.targets": []})
        load_scenario("paper-IV", {"attack.name": "ba"})
    assert [r.getMessage() for r in caplog.records] == [
        "paper-IV: attack.targets is empty: the attack 'ba' attacks no vehicle (the run is a baseline; "
        "attack = \"none\" says so)"]


def test_a_human_driven_target_warns(caplog):
    """Before, a ring target outside fleet.acc_vehicles was taken over without a word."""
    with caplog.at_level(logging.WARNING, logger="sumo_attacks.run.scenario"):
        load_scenario("paper-IV", {"attack.name": "ba", "attack.targets": [1, 2, 4]})
        load_scenario("paper-IV", {"attack.name": "none", "attack.targets": [2]})
        load_scenario("paper-IV", {"attack.name": "ba", "attack.targets": [1, 5, 6]})
    assert [r.getMessage() for r in caplog.records] == [
        "paper-IV: attack.targets 2, 4 not in fleet.acc_vehicles: the attack 'ba' takes over a human-driven "
        "vehicle as if it received V2V data"]
