"""The attacks on the paper's ring in real SUMO, and bad attack input on the command line.

The SUMO runs are made once per module (about 0.5 s each) and shared by the tests below.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sumo_attacks import api
from sumo_attacks.cli import main
from sumo_attacks.sumo.fcd import iter_fcd

RUNS = {
    "baseline_I_ev": {"scenario": "paper-I", "powertrain": "ev", "attack": "none"},
    "baseline_I_ice": {"scenario": "paper-I", "powertrain": "ice", "attack": "none"},
    "baseline_IV_ev": {"scenario": "paper-IV", "powertrain": "ev", "attack": "none"},
    "baseline_IV_ice": {"scenario": "paper-IV", "powertrain": "ice", "attack": "none"},
    "ba_I_ev": {"scenario": "paper-I", "powertrain": "ev", "attack": "ba"},
    "ba_I_ice": {"scenario": "paper-I", "powertrain": "ice", "attack": "ba"},
    "ava_IV_ev": {"scenario": "paper-IV", "powertrain": "ev", "attack": "ava"},
    "ava_IV_ice": {"scenario": "paper-IV", "powertrain": "ice", "attack": "ava"},
    "dpda6_IV_ev": {"scenario": "paper-IV", "powertrain": "ev", "attack": "dpda", "delay_s": 6.0},
    "dpda6_IV_ice": {"scenario": "paper-IV", "powertrain": "ice", "attack": "dpda", "delay_s": 6.0},
    "pa_IV_ev": {"scenario": "paper-IV", "powertrain": "ev", "attack": "pa"},
    "fa_IV_ice": {"scenario": "paper-IV", "powertrain": "ice", "attack": "fa", "mode": "hold"},
    "ma_IV_ev": {"scenario": "paper-IV", "powertrain": "ev", "attack": "ma", "delay_s": 9.0},
}


GOLDEN = Path(__file__).parent / "golden" / "ring" / "plain"


def golden_first(run_id: str) -> tuple[float, str, str]:
    """(time_s, collider, victim) of the first collision in the golden collisions.csv of a catalog run."""
    row = (GOLDEN / run_id / "collisions.csv").read_text().splitlines()[1].split(",")
    return float(row[0]), row[1], row[2]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("attacks")
    return {name: api.run(settings, root / name) for name, settings in RUNS.items()}


@pytest.mark.sumo
@pytest.mark.parametrize("powertrain", ["ev", "ice"])
def test_ba_collides_in_scenario_i(runs, powertrain):
    r = runs[f"ba_I_{powertrain}"]
    first = r.collisions[0]
    # the golden first collision (tests/golden/ring/plain), to the millisecond SUMO keeps
    assert (r.first_collision_s, first.collider, first.victim) == (pytest.approx(golden_first(f"ba_I_{powertrain}")[0], abs=5e-4),
                                                                  *golden_first(f"ba_I_{powertrain}")[1:])
    assert first.collider == "1"  # the attacked vehicle runs into a vehicle it was made blind to
    assert runs[f"baseline_I_{powertrain}"].first_collision_s is None


@pytest.mark.sumo
@pytest.mark.parametrize("powertrain", ["ev", "ice"])
def test_ava_does_not_collide_in_scenario_iv(runs, powertrain):
    r = runs[f"ava_IV_{powertrain}"]
    assert r.first_collision_s is None and r.collisions == []
    # it did act: the during phase differs from the baseline's
    during = {m.phase: m for m in r.metrics}["during"]
    base = {m.phase: m for m in runs[f"baseline_IV_{powertrain}"].metrics}["during"]
    assert during.v_avg_mps != base.v_avg_mps


@pytest.mark.sumo
@pytest.mark.parametrize("powertrain", ["ev", "ice"])
def test_dpda_6s_collides_in_scenario_iv(runs, powertrain):
    r = runs[f"dpda6_IV_{powertrain}"]
    assert 60.0 + 6.0 < r.first_collision_s < 90.0  # within the window, after the first stale message
    t, collider, victim = golden_first(f"dpda-6s_IV_{powertrain}")
    assert (r.first_collision_s, r.collisions[0].collider, r.collisions[0].victim) == (pytest.approx(t, abs=5e-4), collider, victim)
    assert {c.collider for c in r.collisions} & {"1", "5", "6"}
    assert runs[f"baseline_IV_{powertrain}"].first_collision_s is None


def _samples_before(path: Path, end_s: float) -> list[tuple]:
    return [(s.time_s, s.vehicle_id, s.speed_mps, s.gap_m, s.pos_m) for s in iter_fcd(path) if s.time_s < end_s]


@pytest.mark.sumo
@pytest.mark.parametrize("name", [n for n in RUNS if not n.startswith("baseline")])
def test_nothing_changes_before_the_window_opens(runs, name):
    scenario = RUNS[name]["scenario"].split("-")[1]
    baseline = runs[f"baseline_{scenario}_{RUNS[name]['powertrain']}"]
    attacked = runs[name]
    before = _samples_before(attacked.out_dir / "fcd.csv", 60.0)
    assert len(before) > 1000
    assert before == _samples_before(baseline.out_dir / "fcd.csv", 60.0)
    # and the attack does change the trajectory once the window is open
    after = [(s.time_s, s.vehicle_id, s.speed_mps) for s in iter_fcd(attacked.out_dir / "fcd.csv") if 60.0 <= s.time_s < 90.0]
    base_after = [(s.time_s, s.vehicle_id, s.speed_mps) for s in iter_fcd(baseline.out_dir / "fcd.csv") if 60.0 <= s.time_s < 90.0]
    assert after != base_after


@pytest.mark.sumo
def test_run_json_records_attack_params_targets_and_window(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "paper-IV", "--powertrain", "ice", "--attack", "dpda", "--set", "delay_s=8",
                 "--targets", "ids:1,5", "--window", "50:80", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    summary = json.loads((out / "run.json").read_text())
    assert summary["attack"] == {"name": "dpda", "params": {"delay_s": 8.0}}
    assert summary["attacked"] == ["1", "5"]
    assert summary["window_s"] == [50.0, 80.0]
    assert summary["powertrain"] == "ice"
    # the window was honoured: nothing differs from the unattacked run before 50 s
    base = tmp_path / "base"
    assert main(["run", "paper-IV", "--powertrain", "ice", "--out", str(base)]) == 0
    assert _samples_before(out / "fcd.csv", 50.0) == _samples_before(base / "fcd.csv", 50.0)
    assert _samples_before(out / "fcd.csv", 60.0) != _samples_before(base / "fcd.csv", 60.0)


# --------------------------------------------------------------------------- bad input (no SUMO started)

BAD = [
    (["--attack", "teleport"], ("--attack", "teleport", "unknown attack")),
    (["--attack", "dpda", "--set", "bogus=1"], ("bogus", "unknown parameter")),
    (["--attack", "dpda", "--set", "delay_s=six"], ("delay_s", "expected float")),
    (["--attack", "ba", "--set", "hidden=1.5"], ("hidden", "expected int")),
    (["--attack", "dpda", "--set", "delay_s=-1"], ("delay_s", ">= 0")),
    (["--attack", "dpda", "--set", "delay_s=nan"], ("delay_s", "finite")),
    (["--attack", "ba", "--window", "60:200"], ("window",)),
    (["--attack", "ba", "--targets", "ids:1,42"], ("42", "does not exist")),
]


@pytest.mark.parametrize(("extra", "words"), BAD, ids=[" ".join(b[0][1:]) for b in BAD])
def test_bad_attack_input_is_one_line_and_exit_2(capsys, tmp_path, extra, words):
    out = tmp_path / "out"
    code = main(["run", "paper-IV", *extra, "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2
    assert "Traceback" not in captured.err + captured.out
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("sumo-attacks: error: ")
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not out.exists()  # refused before anything ran


def test_bad_attack_input_from_the_installed_command(tmp_path):
    exe = Path(sys.executable).with_name("sumo-attacks")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "sumo_attacks"]
    proc = subprocess.run([*cmd, "run", "paper-IV", "--attack", "dpda", "--set", "delay_s=-6", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=60, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "delay_s" in proc.stderr
