"""tools/truth_control.py (the commanded truth against plain SUMO over seeds) and
tools/replay_divergence.py (plain SUMO replayed by setSpeed)."""

from __future__ import annotations

import argparse
import json
import math

import pytest

from generated_nets import one_lane_grid, write_straight_road, write_sumocfg
from tool_modules import load_tool

truth_control = load_tool("truth_control")
replay_divergence = load_tool("replay_divergence")


def test_seed_lists():
    assert truth_control.seed_list("1-3,7") == [1, 2, 3, 7]
    assert truth_control.seed_list("5") == [5]
    for bad in ("3-1", "a", "1-b"):
        with pytest.raises(argparse.ArgumentTypeError):
            truth_control.seed_list(bad)


def test_sign_test():
    assert truth_control.sign_test_p(0, 10) == pytest.approx(2 / 1024)
    assert truth_control.sign_test_p(10, 10) == pytest.approx(2 / 1024)
    assert truth_control.sign_test_p(2, 10) == pytest.approx(2 * (1 + 10 + 45) / 1024)
    assert truth_control.sign_test_p(5, 10) == 1.0


def test_summary_counts_and_skips_invalid_seeds():
    text = truth_control.summary("x", [-1.0, 2.0, 4.0, math.nan])
    assert text == "x: mean +1.67 %, median +2.00 %, 1 of 3 below 0 (sign test p = 1), mean |dev| 2.33 %"
    assert truth_control.summary("x", [math.nan]) == "x: no valid seed"


def test_targeted_v_avg_reads_the_during_row(tmp_path):
    (tmp_path / "metrics.csv").write_text(
        "group,phase,start_s,end_s,v_avg_mps,vsd_mean_mps,ssd_mean_m,thw_mean_s,vehicles,valid\n"
        "targeted,pre,0,0,,,,,0,false\n"
        "targeted,during,0,10,7.250000,1,2,3,4,true\n"
        "all,during,0,10,9.0,1,2,3,4,true\n")
    assert truth_control.targeted_v_avg(tmp_path) == (7.25, True)
    (tmp_path / "metrics.csv").write_text(
        "group,phase,start_s,end_s,v_avg_mps,vsd_mean_mps,ssd_mean_m,thw_mean_s,vehicles,valid\n"
        "targeted,during,0,10,7.25,1,2,3,4,false\n")
    assert truth_control.targeted_v_avg(tmp_path) == (7.25, False)  # after a collision: the run's V_avg, marked
    (tmp_path / "metrics.csv").write_text(
        "group,phase,start_s,end_s,v_avg_mps,vsd_mean_mps,ssd_mean_m,thw_mean_s,vehicles,valid\n"
        "targeted,during,0,0,,,,,0,false\n")
    v_avg, valid = truth_control.targeted_v_avg(tmp_path)
    assert math.isnan(v_avg) and not valid


def test_a_missing_configuration_is_one_line(tmp_path, capsys):
    """A missing --sumocfg: one line naming the option, exit 2 (so is a failed run: its last line)."""
    with pytest.raises(SystemExit) as exc:
        truth_control.get_options(["--sumocfg", str(tmp_path / "none.sumocfg")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--sumocfg: no such file" in err and len(err.strip().splitlines()) == 1


@pytest.mark.sumo
def test_the_controls_and_the_noise_run_are_the_runs_they_say(tmp_path, capsys):
    """Two seeds of a 3x3 priority grid with dawdling: plain SUMO commands nothing, the truth
    commands every step, the noise run has plain SUMO's targets at the seed + 1000, and each printed
    deviation is the one of the runs' metrics.csv."""
    cfg = one_lane_grid(tmp_path, "priority", 'sigma="0.5" speedDev="0.1"', trips_end_s=60.0, end_s=90.0)
    folder = tmp_path / "runs"
    code = truth_control.main(truth_control.get_options(
        ["--sumocfg", str(cfg), "--seeds", "1-2", "--window", "0:90", "--noise", "--folder", str(folder)]))
    out = capsys.readouterr().out
    assert code == 0
    for s in (1, 2):
        plain = json.loads((folder / f"plain-{s}" / "run.json").read_text())
        truth = json.loads((folder / f"truth-{s}" / "run.json").read_text())
        noise = json.loads((folder / f"noise-{s}" / "run.json").read_text())
        assert plain["attack"]["name"] == noise["attack"]["name"] == "none" and truth["attack"]["name"] == "truth"
        assert plain["commands"] == 0 and truth["commands"] > 0
        assert plain["targeted"] and noise["targeted"] == plain["targeted"] == truth["targeted"]
        assert plain["seed"] == truth["seed"] == s and noise["seed"] == s + 1000
        v_plain = truth_control.targeted_v_avg(folder / f"plain-{s}")[0]
        dev = 100.0 * (truth_control.targeted_v_avg(folder / f"truth-{s}")[0] / v_plain - 1.0)
        noise_dev = 100.0 * (truth_control.targeted_v_avg(folder / f"noise-{s}")[0] / v_plain - 1.0)
        row = next(line for line in out.splitlines() if line.startswith(f"| {s} |"))
        assert f"{dev:+.2f} %" in row and row.endswith(f"{noise_dev:+.2f} % |")
    assert "truth vs plain: mean" in out and "plain at seed + 1000 vs plain: mean" in out


@pytest.mark.sumo
def test_a_replay_without_randomness_is_plain_sumo(tmp_path, capsys):
    """Cars that start from 0 and speed up: each commanded its own plain-SUMO speed of the next step
    drives plain SUMO's trajectory (a command a step late or early would part at once)."""
    write_straight_road(tmp_path)
    (tmp_path / "r.rou.xml").write_text('<routes><vType id="car" sigma="0" speedDev="0"/><flow id="f" type="car" begin="0" '
                                        'end="30" vehsPerHour="900" from="AB" to="AB" departSpeed="0"/></routes>')
    cfg = write_sumocfg(tmp_path, "r.net.xml", "r.rou.xml", 120)
    assert replay_divergence.main(replay_divergence.get_options(["--sumocfg", str(cfg), "--every", "1"])) == 0
    out = capsys.readouterr().out
    assert "(8 vehicles)" in out
    assert "the replay is plain SUMO" in out


@pytest.mark.sumo
def test_a_replay_at_priority_junctions_parts_and_says_where(tmp_path, capsys):
    """SUMO plans a commanded car's link approach from the command (its speed after the step's
    junction decisions and dawdling): a 5x5 one-lane priority grid with sigma 0.5 parts from plain
    SUMO (SUMO 1.28 at 86 s, 1.26 at 105.5 s), and the tool says where."""
    cfg = one_lane_grid(tmp_path, "priority", 'sigma="0.5" speedDev="0.1"', period_s=1.2, size=5)
    assert replay_divergence.main(replay_divergence.get_options(["--sumocfg", str(cfg)])) == 0
    out = capsys.readouterr().out
    assert "first divergence at" in out
    line = next(line for line in out.splitlines() if line.startswith("the commanded vehicles' samples"))
    parted, total = (int(x) for x in line.split(": ")[1].split(" of "))
    assert 0 < parted < total


@pytest.mark.sumo
def test_a_failing_run_is_one_line_and_exit_2(tmp_path, capsys):
    """A targets spec sumo-attacks refuses: both controls fail, one line says so (the first), exit 2."""
    cfg = one_lane_grid(tmp_path, "priority", trips_end_s=10.0, end_s=20.0)
    with pytest.raises(SystemExit) as exc:
        truth_control.main(truth_control.get_options(["--sumocfg", str(cfg), "--seeds", "1", "--targets", "bogus:1"]))
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("truth_control: a run failed (2): ") and "--targets" in err[0]
