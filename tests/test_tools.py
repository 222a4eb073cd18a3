"""tools/fcd_metrics.py: metrics.csv from any FCD file; bad input is one line and exit 2."""

from __future__ import annotations

import csv
import io
import subprocess
import sys
from pathlib import Path

import pytest

from tool_modules import TOOLS, load_tool

fcd_metrics = load_tool("fcd_metrics")


@pytest.fixture
def small_fcd(write_fcd) -> Path:
    """Two vehicles at 0.5 s steps over 0..4 s; vehicle a speeds up (1, 2, 3, ...), b is steady."""
    steps = []
    for k in range(9):
        t = 0.5 * k
        steps.append((t, [
            {"id": "b", "type": "HDV", "speed": "4.00", "leaderID": "a", "leaderGap": f"{20 + (k % 2):.2f}"},
            {"id": "a", "type": "EV-ACC", "speed": f"{1.0 + k:.2f}", "leaderID": "b", "leaderGap": "30.00"},
        ]))
    return write_fcd(steps)


def _rows(text: str) -> list[dict]:
    return list(csv.DictReader(io.StringIO(text)))


def test_metrics_of_a_generated_fcd(small_fcd, capsys):
    code = fcd_metrics.main(fcd_metrics.get_options([str(small_fcd), "--phases", "early=0:2,late=2:4"]))
    out = capsys.readouterr().out
    assert code == 0
    assert out.splitlines()[0] == "phase,start_s,end_s,v_avg_mps,vsd_mean_mps,ssd_mean_m,thw_mean_s,valid"
    early, late = _rows(out)
    # early: t = 0, 0.5, 1, 1.5 -> a at 1..4 (mean 2.5), b at 4; late: a at 5..8 (mean 6.5)
    assert float(early["v_avg_mps"]) == pytest.approx((2.5 + 4.0) / 2, abs=1e-6)
    assert float(late["v_avg_mps"]) == pytest.approx((6.5 + 4.0) / 2, abs=1e-6)
    assert float(early["ssd_mean_m"]) == pytest.approx((0.0 + 0.5) / 2, abs=1e-6)
    thw_a = sum(30.0 / v for v in (1, 2, 3, 4)) / 4
    thw_b = sum(g / 4.0 for g in (20, 21, 20, 21)) / 4
    assert float(early["thw_mean_s"]) == pytest.approx((thw_a + thw_b) / 2, abs=1e-6)
    assert early["valid"] == late["valid"] == "true"


def test_vehicle_filter_and_first_collision(small_fcd, capsys):
    options = fcd_metrics.get_options([str(small_fcd), "--phases", "early=0:2,late=2:4",
                                       "--vehicles", "b", "--first-collision-s", "3.0"])
    assert fcd_metrics.main(options) == 0
    early, late = _rows(capsys.readouterr().out)
    assert float(early["v_avg_mps"]) == pytest.approx(4.0, abs=1e-6)
    assert float(early["vsd_mean_mps"]) == pytest.approx(0.0, abs=1e-6)
    assert (early["valid"], late["valid"]) == ("true", "false")


def test_default_phases_are_the_papers():
    options = fcd_metrics.get_options(["x.xml"])
    assert [(p.name, p.start_s, p.end_s) for p in options.phase_list] == [
        ("pre", 30.0, 60.0), ("during", 60.0, 90.0), ("post", 90.0, 120.0),
    ]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--phases", "pre=30"], "--phases"),
        (["--phases", "pre=60:30"], "START < END"),
        (["--phases", "pre=a:b"], "NAME=START:END"),
        (["--phases", "pre=0:1,pre=1:2"], "twice"),
        (["--first-collision-s", "soon"], "--first-collision-s"),
        (["--vehicles", ","], "--vehicles"),
    ],
)
def test_bad_options_one_line_exit_2(small_fcd, capsys, args, words):
    with pytest.raises(SystemExit) as info:
        fcd_metrics.get_options([str(small_fcd), *args])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert len(err.strip().splitlines()) == 1 and words in err and "Traceback" not in err


def test_bad_file_one_line_exit_2(tmp_path, capsys):
    missing = tmp_path / "missing.xml"
    assert fcd_metrics.main(fcd_metrics.get_options([str(missing)])) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(missing) in err and "not found" in err

    broken = tmp_path / "broken.xml"
    broken.write_text('<fcd-export><timestep time="0"><vehicle id="a" speed="x"/></timestep></fcd-export>')
    assert fcd_metrics.main(fcd_metrics.get_options([str(broken)])) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "vehicle.speed" in err


def test_runs_as_a_script(small_fcd, tmp_path):
    proc = subprocess.run([sys.executable, str(TOOLS / "fcd_metrics.py"), str(small_fcd), "--phases", "all=0:5"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    (row,) = _rows(proc.stdout)
    assert row["phase"] == "all" and float(row["v_avg_mps"]) == pytest.approx((5.0 + 4.0) / 2, abs=1e-6)
    proc = subprocess.run([sys.executable, str(TOOLS / "fcd_metrics.py"), str(tmp_path / "none.xml")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout == "" and len(proc.stderr.strip().splitlines()) == 1


def test_csv_fcd_gives_the_same_metrics_as_xml(small_fcd, tmp_path, capsys):
    """The same samples as SUMO's CSV FCD (plain and gzipped): the same metrics.csv as from the XML."""
    import gzip

    from sumo_attacks.sumo.fcd import iter_fcd

    lines = ["timestep_time;vehicle_id;vehicle_type;vehicle_speed;vehicle_leaderID;vehicle_leaderGap"]
    lines += [f"{s.time_s:.2f};{s.vehicle_id};{s.vehicle_type};{s.speed_mps:.2f};{'b' if s.vehicle_id == 'a' else 'a'};{s.gap_m:.2f}"
              for s in iter_fcd(small_fcd)]
    (tmp_path / "f.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "f.csv.gz").write_bytes(gzip.compress((tmp_path / "f.csv").read_bytes()))
    outs = []
    for path in (small_fcd, tmp_path / "f.csv", tmp_path / "f.csv.gz"):
        assert fcd_metrics.main(fcd_metrics.get_options([str(path), "--phases", "early=0:2,late=2:4"])) == 0
        outs.append(capsys.readouterr().out)
    assert outs[0] == outs[1] == outs[2] and len(outs[0].splitlines()) == 3


def test_run_experiments_refuses_an_unknown_id_in_one_line(capsys):
    run_experiments = load_tool("run_experiments")
    assert run_experiments.main(["ba_IV_ev", "ba_V_ev"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ba_V_ev" in err and "ba_IV_ev" not in err and "baseline" in err


@pytest.mark.sumo
def test_run_experiments_runs_the_reproductions_task(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # its temporary folder, removed at the end
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    run_experiments = load_tool("run_experiments")
    assert run_experiments.main(["baseline_I_ev"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("baseline_I_ev: ") and out.rstrip().endswith("s CPU, ok")
    assert list(tmp_path.iterdir()) == []
