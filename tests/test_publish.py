"""Publishing swaps a complete staging folder with the run folder (no SUMO started).

The kill-at-every-step test with real runs is tests/test_atomic_sumo.py; here: the swap itself,
what is carried into the new folder and what is not, and the file-by-file fallback.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from types import SimpleNamespace

import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run import publish
from sumo_attacks.run.publish import exchange_folders, publish_run
from sumo_attacks.sumo.fcd import Collision


def test_exchange_swaps_two_folders(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    (a / "x").write_text("in a")
    (b / "y").write_text("in b")
    assert exchange_folders(a, b)  # ext4 and tmpfs have RENAME_EXCHANGE
    assert [p.name for p in a.iterdir()] == ["y"] and [p.name for p in b.iterdir()] == ["x"]


def _previous_run(out: Path) -> None:
    out.mkdir()
    for name, text in (("run.json", '{"old": true}\n'), ("metrics.csv", "old\n"), ("energy.csv", "old\n"),
                       ("fcd.xml", "<old/>\n"), ("notes.txt", "the user's\n")):
        (out / name).write_text(text)
    (out / "figures").mkdir()
    (out / "figures" / "a.png").write_bytes(b"png")
    (out / ".run-1-stale").mkdir()  # what a killed run left behind
    (out / ".git").write_text("gitdir: elsewhere\n")  # the user's hidden entries
    (out / ".notes").mkdir()
    (out / ".notes" / "x").write_text("kept\n")


def _publish(out: Path) -> None:
    work = out / ".run-2-now"
    work.mkdir()
    (work / "fcd.xml").write_text("<new/>\n")
    (work / "ring.net.xml").write_text("<net/>\n")  # a work file, not an output
    measured = SimpleNamespace(devices=None, metrics_rows=None, device_rows=None, metrics=[], energy_rows=[], fcd_file="fcd.xml")
    publish_run(out, work, {"new": True}, [Collision(1.5, "3", "2", "collision")], measured, [], 1.5)


@pytest.mark.parametrize("swap", [True, False], ids=["swap", "file-by-file"])
def test_the_new_run_replaces_the_previous_one_and_keeps_the_users_files(tmp_path, monkeypatch, swap):
    out = tmp_path / "out"
    _previous_run(out)
    if not swap:
        monkeypatch.setattr(publish, "exchange_folders", lambda a, b: False)
    _publish(out)
    visible = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    # energy.csv and metrics.csv were the previous run's: a run that does not write them drops them
    assert visible == ["collisions.csv", "fcd.xml", "figures", "notes.txt", "run.json"]
    assert json.loads((out / "run.json").read_text()) == {"new": True}
    assert (out / "fcd.xml").read_text() == "<new/>\n"
    assert (out / "collisions.csv").read_text().splitlines()[1] == "1.500000,3,2,collision"
    assert (out / "notes.txt").read_text() == "the user's\n" and (out / "figures" / "a.png").read_bytes() == b"png"
    # before: the swap dropped every hidden entry with the previous contents (a worktree's .git with it)
    assert (out / ".git").read_text() == "gitdir: elsewhere\n" and (out / ".notes" / "x").read_text() == "kept\n"
    if swap:  # the whole previous folder is gone, leftovers and the work folder with it; nothing beside it
        assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == [".git", ".notes"]
        assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_fresh_folder_gets_the_run(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    _publish(out)
    assert sorted(p.name for p in out.iterdir()) == ["collisions.csv", "fcd.xml", "run.json"]


def test_a_config_error_crosses_processes_whole():
    err = pickle.loads(pickle.dumps(ConfigError("a.toml", "field", "expected x")))
    assert type(err) is ConfigError and (err.source, err.field, err.problem, str(err)) == ("a.toml", "field", "expected x",
                                                                                          "a.toml: field: expected x")


def test_versions_are_checked_before_the_out_folder_is_made(tmp_path, monkeypatch):
    from sumo_attacks.run import runner
    from sumo_attacks.run.config import from_settings

    def disagree():
        raise ConfigError("installation", "SUMO packages", "versions differ")

    monkeypatch.setattr(runner, "check_sumo_versions", disagree)
    with pytest.raises(ConfigError, match="versions differ"):
        runner.run(from_settings({"scenario": "paper-IV"}, "test"), tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_the_sweep_checks_versions_once_before_any_write(tmp_path, monkeypatch):
    from sumo_attacks.campaigns import sweep

    calls = []

    def disagree():
        calls.append(1)
        raise ConfigError("installation", "SUMO packages", "versions differ")

    monkeypatch.setattr(sweep, "check_sumo_versions", disagree)
    study = sweep.parse_sweep({"base": {"scenario": "paper-IV", "attack": "dpda"}, "grid": {"delay_s": [4.0, 6.0]}}, "s.toml")
    with pytest.raises(ConfigError, match="versions differ"):
        sweep.run_sweep(study, tmp_path / "sweep", progress=False)
    assert calls == [1] and not (tmp_path / "sweep").exists()


def test_rerun_names_the_packages_whose_version_changed():
    from sumo_attacks.run.rerun import RerunReport

    then = {"libsumo": "1.27.0", "traci": "1.28.0", "pyarrow": "23.0.1"}
    now = {"libsumo": "1.28.0", "traci": "1.28.0", "pyarrow": "24.0.0"}
    report = RerunReport(Path("a"), Path("b"), (), (), "1.27.0", "1.28.0", then, now)
    assert report.version_changes == ("libsumo 1.27.0 then, 1.28.0 now", "pyarrow 23.0.1 then, 24.0.0 now")
    assert RerunReport(Path("a"), Path("b"), (), (), "", "", {}, now).version_changes == ()  # recorded before versions were
