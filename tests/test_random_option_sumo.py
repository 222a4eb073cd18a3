"""SUMO's `random` option (a seed from the clock) against the run's --seed, with real SUMO
(sumo_attacks/run/sources.py): the seed holds, and a sweep says so once."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from sumo_attacks.campaigns.sweep import load_sweep, run_sweep
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run.runner import run_settings

pytestmark = pytest.mark.sumo

SETTINGS = {"targets": "fraction:0.5", "window": "20:50", "attack": "pa", "sumo_args": ["--end", "60"]}


@pytest.fixture
def random_cfg(grid, tmp_path) -> Path:
    """The 4x4 grid with SUMO's random switched on in its configuration, and speeds SUMO draws."""
    d = tmp_path / "net"
    d.mkdir()
    shutil.copy(grid.parent / "grid.net.xml", d)
    (d / "grid.rou.xml").write_text((grid.parent / "grid.rou.xml").read_text().replace('speedDev="0"', 'speedDev="0.3"'))
    cfg = d / "rnd.sumocfg"
    cfg.write_text(grid.read_text().replace("<time>", '<random_number><random value="true"/></random_number><time>'))
    return cfg


def _metrics(folder: Path) -> str:
    return (folder / "metrics.csv").read_text()


def test_the_runs_seed_holds_over_the_configurations_random(random_cfg, grid, tmp_path, caplog):
    first = run_settings({"sumocfg": str(random_cfg), "seed": 4, **SETTINGS}, tmp_path / "a")
    second = run_settings({"sumocfg": str(random_cfg), "seed": 4, **SETTINGS}, tmp_path / "b")
    assert _metrics(tmp_path / "a") == _metrics(tmp_path / "b")
    assert first.collisions == second.collisions
    other = run_settings({"sumocfg": str(random_cfg), "seed": 5, **SETTINGS}, tmp_path / "c")
    assert _metrics(tmp_path / "c") != _metrics(tmp_path / "a")  # the seed does something
    assert "--random" in first.summary["sumo_args"] and other.summary["warnings"][0].endswith("switched off for the run")
    assert sum("random true seeds SUMO from the clock" in r.getMessage() for r in caplog.records) == 3
    with pytest.raises(ConfigError) as err:  # both after `--` and --seed: which one was meant cannot be known
        run_settings({"sumocfg": str(grid), "seed": 4, **SETTINGS,
                      "sumo_args": ["--random", "true"]}, tmp_path / "d")
    assert err.value.source == "-- --random" and not (tmp_path / "d").exists()


def test_a_sweep_says_a_runs_warning_once_and_each_run_json_keeps_it(random_cfg, tmp_path, capfd):
    (tmp_path / "s.toml").write_text('[base]\nsumocfg = "net/rnd.sumocfg"\ntargets = "fraction:0.5"\nwindow = "20:50"\n'
                                     'sumo_args = ["--end", "60"]\n[grid]\nattack = ["pa", "truth"]\nseed = [1, 2]\n')
    outcome = run_sweep(load_sweep(tmp_path / "s.toml"), tmp_path / "sw", workers=2, progress=False)
    assert (outcome.ok, outcome.failed) == (4, 0)
    assert capfd.readouterr().err.count("random true seeds SUMO from the clock") == 1
    for folder in (tmp_path / "sw" / "runs").iterdir():
        assert "random true seeds SUMO" in json.loads((folder / "run.json").read_text())["warnings"][0]
        assert (folder / "sumo.log").is_file() and not (folder / "sumo-outputs").exists()  # the config names no output
