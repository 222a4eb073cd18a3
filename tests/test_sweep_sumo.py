"""Sweeps with real SUMO: tiny grids of 20 s runs through the local pool and a Dask LocalCluster."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pandas as pd
import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.campaigns.executors import LocalExecutor
from sumo_attacks.campaigns.results import RESULTS_FILE, RunTask, execute_run, failed_row, read_results
from sumo_attacks.campaigns.sweep import load_sweep, run_sweep

pytestmark = pytest.mark.sumo

SHORT = (
    'simulation.duration_s = 20.0\nwindow = "5:15"\n'
    "phases.pre = [0.0, 5.0]\nphases.during = [5.0, 15.0]\nphases.post = [15.0, 20.0]\n"
)
GRID = '[base]\nscenario = "paper-IV"\nattack = "dpda"\n' + SHORT + '[grid]\ndelay_s = [0.5, 3.0]\npowertrain = ["ev", "ice"]\n'
# columns that depend on the machine, not on the simulation
MACHINE_COLUMNS = ("wall_time_s", "worker_peak_rss_mb")


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_sweep_writes_one_row_and_one_folder_per_run(tmp_path):
    sweep = load_sweep(write(tmp_path, GRID))
    out = tmp_path / "out"
    outcome = run_sweep(sweep, out, workers=2, progress=False)
    assert (outcome.total, outcome.ok, outcome.failed, outcome.skipped) == (4, 4, 0, 0)
    frame, meta = read_results(out / RESULTS_FILE)
    assert len(frame) == 4 and frame["run_id"].is_unique
    assert meta["swept"] == ["powertrain", "delay_s"]
    for col in ("delay_s", "powertrain", "status", "error", "first_collision_s", "collided",
                "pre_v_avg_mps", "during_v_avg_mps", "during_thw_mean_s", "post_ssd_mean_m", "attacked"):
        assert col in frame.columns, col
    assert str(frame["collided"].dtype) == "boolean"
    assert set(frame["status"]) == {"ok"} and frame["error"].isna().all()
    assert sorted(zip(frame["powertrain"], frame["delay_s"])) == [("ev", 0.5), ("ev", 3.0), ("ice", 0.5), ("ice", 3.0)]
    assert (frame["during_v_avg_mps"] > 0).all()
    # the collided flag agrees with first_collision_s, run by run
    assert (frame["collided"].astype(bool) == frame["first_collision_s"].notna()).all()
    for rid in frame["run_id"]:
        folder = out / "runs" / rid
        assert {"fcd.csv", "metrics.csv", "collisions.csv", "run.json"} <= {p.name for p in folder.iterdir()}
    assert not [p for p in (out / "runs").iterdir() if p.name.startswith(".")]


def test_a_failing_run_is_recorded_and_the_others_finish(tmp_path, scenario_file):
    good = scenario_file("paper-I", filename="good.toml")
    doomed = scenario_file("paper-I", filename="doomed.toml")
    sweep = load_sweep(write(tmp_path, f'[base]\nattack = "dpda"\n{SHORT}[grid]\nscenario = ["{good}", "{doomed}"]\ndelay_s = [1.0, 2.0]\n'))
    runs = sweep.runs()  # validated while both files exist
    doomed.unlink()  # so the worker's run of doomed.toml fails
    out = tmp_path / "out"
    outcome = run_sweep(sweep, out, workers=2, progress=False, runs=runs)
    assert (outcome.ok, outcome.failed) == (2, 2)
    frame, _ = read_results(out)
    failed = frame[frame["status"] == "failed"]
    assert set(failed["scenario"]) == {str(doomed)}
    assert failed["error"].str.contains("file not found").all()
    assert failed["collided"].isna().all()
    ok = frame[frame["status"] == "ok"]
    assert set(ok["scenario"]) == {str(good)} and ok["during_v_avg_mps"].notna().all()
    for rid in failed["run_id"]:
        assert (out / "runs" / rid / "error.txt").is_file()

    # a resumed sweep reruns the failed runs (the file is back) and leaves the finished ones
    doomed.write_text(good.read_text(encoding="utf-8"), encoding="utf-8")
    again = run_sweep(sweep, out, workers=2, progress=False, resume=True, runs=runs)
    assert (again.skipped, again.ok, again.failed) == (2, 2, 0)
    assert set(read_results(out)[0]["status"]) == {"ok"}


def crash_if_doomed(task: RunTask) -> dict:
    """A run function whose doomed runs kill their worker process, as a crashing SUMO would."""
    if "doomed" in task.run_id:
        os._exit(7)
    return execute_run(task)


def test_a_run_that_kills_its_worker_is_failed_and_the_others_finish(tmp_path, scenario_file):
    good = scenario_file("paper-I", filename="good.toml")
    doomed = scenario_file("paper-I", filename="doomed.toml")
    sweep = load_sweep(write(tmp_path, f'[base]\nattack = "dpda"\n{SHORT}[grid]\nscenario = ["{good}", "{doomed}"]\ndelay_s = [1.0, 2.0]\n'))
    out = tmp_path / "out"
    tasks = [RunTask(r.run_id, r.settings, r.swept, str(out), "keep", sweep.source) for r in sweep.runs()]
    rows = {row["run_id"]: row for row in LocalExecutor(2, crash_if_doomed, failed_row).map_unordered(tasks)}
    assert len(rows) == 4
    for rid, row in rows.items():
        if "doomed" in rid:
            assert row["status"] == "failed" and row["error"].startswith("WorkerDied")
            assert (out / "runs" / rid / "run.json").is_file()
        else:
            assert row["status"] == "ok", row["error"]


ROUTES = """<routes>
  <vType id="car" carFollowModel="IDM" accel="1.0" decel="1.5" tau="1.0" minGap="2.0" maxSpeed="20" speedDev="0" length="5"/>
  <route id="loop" edges="e0 e1 e2 e3" repeat="20"/>
  <vehicle id="v0" type="car" route="loop" depart="0" departPos="60" departSpeed="0"/>
  <vehicle id="v1" type="car" route="loop" depart="0" departPos="30" departSpeed="0"/>
  <vehicle id="v2" type="car" route="loop" depart="0" departPos="0" departSpeed="0"/>
</routes>
"""
SUMOCFG = """<configuration>
  <input><net-file value="{net}"/><route-files value="r.rou.xml"/></input>
  <time><begin value="0"/><end value="30"/><step-length value="0.1"/></time>
</configuration>
"""


def test_sumocfg_sweep_records_a_sumo_error_and_runs_the_rest(tmp_path):
    from sumo_attacks.core.resources import bundled_network_path

    net = bundled_network_path("ring300.net.xml")
    assert net is not None
    (tmp_path / "r.rou.xml").write_text(ROUTES, encoding="utf-8")
    (tmp_path / "ring.sumocfg").write_text(SUMOCFG.format(net=net), encoding="utf-8")
    (tmp_path / "broken.net.xml").write_text("not a network\n", encoding="utf-8")
    (tmp_path / "broken.sumocfg").write_text(SUMOCFG.format(net="broken.net.xml"), encoding="utf-8")
    sweep = load_sweep(write(tmp_path, '[base]\ntargets = "ids:v1"\nwindow = "5:15"\n'
                             '[grid]\nsumocfg = ["ring.sumocfg", "broken.sumocfg"]\nattack = ["dpda", "pa"]\n'))
    outcome = run_sweep(sweep, tmp_path / "out", workers=2, progress=False)
    assert (outcome.ok, outcome.failed) == (2, 2)
    frame, _ = read_results(tmp_path / "out")
    failed = frame[frame["status"] == "failed"]
    assert failed["sumocfg"].str.endswith("broken.sumocfg").all()
    # SUMO refusing the net as it starts: bad input naming the file (sumo/start_messages.py)
    assert failed["error"].str.startswith("ConfigError").all() and failed["error"].str.contains("broken.net.xml").all()
    ok = frame[frame["status"] == "ok"]
    assert ok["sumocfg"].str.endswith("ring.sumocfg").all()
    assert ok["during_v_avg_mps"].notna().all() and ok["targeted_during_v_avg_mps"].notna().all()
    assert set(ok["attacked"]) == {"v1"}


def _stamp(path: Path) -> tuple[int, int]:
    st = path.stat()
    return st.st_ino, st.st_mtime_ns


def test_resume_skips_finished_runs_and_reruns_a_half_written_one(tmp_path):
    sweep = load_sweep(write(tmp_path, GRID.replace('powertrain = ["ev", "ice"]', 'powertrain = ["ev"]')
                             .replace("[0.5, 3.0]", "[0.5, 1.0, 3.0]")))
    out = tmp_path / "out"
    run_sweep(sweep, out, workers=2, progress=False)
    folders = sorted((out / "runs").iterdir())
    assert len(folders) == 3
    kept, half = folders[:2], folders[2]
    before = {f.name: (_stamp(f), _stamp(f / "run.json"), _stamp(f / "fcd.csv")) for f in kept}
    # a run killed half-way through publishing: files there, no run.json
    (half / "run.json").unlink()
    (half / "metrics.csv").write_text("phase\n", encoding="utf-8")
    leftover = out / "runs" / f".{half.name}.part-deadbeef"
    leftover.mkdir()
    (leftover / "fcd.csv").write_text("timestep_time;vehicle_id\n", encoding="utf-8")

    with pytest.raises(ConfigError, match="--resume"):
        run_sweep(sweep, out, workers=1, progress=False)

    outcome = run_sweep(sweep, out, workers=2, progress=False, resume=True)
    assert (outcome.skipped, outcome.ok, outcome.failed) == (2, 1, 0)
    after = {f.name: (_stamp(f), _stamp(f / "run.json"), _stamp(f / "fcd.csv")) for f in kept}
    assert after == before  # never rewritten
    assert (half / "run.json").is_file() and "during" in (half / "metrics.csv").read_text(encoding="utf-8")
    assert not leftover.exists()
    frame, _ = read_results(out)
    assert len(frame) == 3 and set(frame["status"]) == {"ok"}


def _comparable(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=[c for c in MACHINE_COLUMNS if c in frame.columns]).sort_values("run_id").reset_index(drop=True)


def test_dask_local_cluster_gives_the_same_results_as_the_local_pool(tmp_path):
    pytest.importorskip("distributed", reason="the optional Dask extra is not installed (pip install '.[dask]'); the Dask executor cannot be tested")
    sweep = load_sweep(write(tmp_path, GRID))
    run_sweep(sweep, tmp_path / "local", workers=2, progress=False)
    outcome = run_sweep(sweep, tmp_path / "dask", workers=2, executor="dask", progress=False)
    assert (outcome.ok, outcome.failed) == (4, 0)
    local, _ = read_results(tmp_path / "local")
    dask, _ = read_results(tmp_path / "dask")
    pd.testing.assert_frame_equal(_comparable(local), _comparable(dask))
    sizes = {p.name: os.path.getsize(p / "fcd.csv") for p in (tmp_path / "dask" / "runs").iterdir()}
    assert len(sizes) == 4 and min(sizes.values()) > 0


def test_dask_existing_scheduler(tmp_path):
    distributed = pytest.importorskip("distributed", reason="the optional Dask extra is not installed (pip install '.[dask]'); the Dask executor cannot be tested")
    sweep = load_sweep(write(tmp_path, GRID.replace('powertrain = ["ev", "ice"]', 'powertrain = ["ice"]')))
    run_sweep(sweep, tmp_path / "local", workers=1, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        outcome = run_sweep(sweep, tmp_path / "remote", executor="dask", scheduler=cluster.scheduler_address, progress=False)
    assert (outcome.ok, outcome.failed) == (2, 0)
    pd.testing.assert_frame_equal(_comparable(read_results(tmp_path / "local")[0]), _comparable(read_results(tmp_path / "remote")[0]))


def test_sweep_command_shows_progress_on_stderr(tmp_path, capsys, monkeypatch):
    """On a terminal (stderr a tty) the sweep draws its bar; sumo_attacks/campaigns/progress.py."""
    from sumo_attacks.campaigns import sweep
    from sumo_attacks.cli import main

    monkeypatch.setattr(sweep, "show_progress", lambda requested, stream=None: bool(requested))

    path = write(tmp_path, GRID.replace('powertrain = ["ev", "ice"]', 'powertrain = ["ev"]'))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "2"]) == 0
    captured = capsys.readouterr()
    assert "2 runs (2 ok, 0 failed, 0 already done)" in captured.out
    assert "2/2" in captured.err and "ok=2" in captured.err and "failed=0" in captured.err and "run/s" in captured.err


@pytest.mark.parametrize("mode", ["gzip", "drop"])
def test_output_fcd_modes(tmp_path, mode):
    import gzip

    path = write(tmp_path, GRID.replace('powertrain = ["ev", "ice"]', 'powertrain = ["ev"]').replace("[0.5, 3.0]", "[3.0]")
                 + f'[output]\nfcd = "{mode}"\n')
    run_sweep(load_sweep(path), tmp_path / "out", workers=1, progress=False)
    (folder,) = (tmp_path / "out" / "runs").iterdir()
    names = {p.name for p in folder.iterdir()}
    assert "fcd.csv" not in names and {"metrics.csv", "run.json"} <= names
    if mode == "gzip":
        with gzip.open(folder / "fcd.csv.gz", "rt", encoding="utf-8") as fh:
            assert fh.readline().startswith("timestep_time;vehicle_id")
    else:
        assert "fcd.csv.gz" not in names
    frame, _ = read_results(tmp_path / "out")
    assert frame["during_v_avg_mps"].notna().all()  # metrics come from the FCD before it is dropped


def test_a_sweep_whose_every_run_sumo_refuses_is_bad_input(grid, tmp_path, capsys):
    """A malformed net file passes the sweep's own checks (they do not start SUMO) and SUMO refuses it in
    every run: before, exit 1 with every run failed, where `run` says exit 2; now one line and exit 2."""
    from sumo_attacks.cli import main

    shutil.copy(grid.parent / "grid.rou.xml", tmp_path / "grid.rou.xml")
    (tmp_path / "broken.net.xml").write_text("<net", encoding="utf-8")
    (tmp_path / "broken.sumocfg").write_text(
        '<configuration><input><net-file value="broken.net.xml"/><route-files value="grid.rou.xml"/></input>'
        '<time><end value="60"/></time></configuration>', encoding="utf-8")
    sweep = tmp_path / "broken.toml"
    sweep.write_text('[base]\nsumocfg = "broken.sumocfg"\ntargets = "fraction:0.5"\nwindow = "5:40"\nattack = "ba"\n'
                     '[grid]\nseed = [1, 2]\n', encoding="utf-8")
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "broken.net.xml" in err[0] and "SUMO refused it" in err[0], err
    assert (tmp_path / "out" / "results.parquet").is_file()  # the runs' records stay


def test_refused_input_only_when_every_run_failed_on_bad_input():
    from sumo_attacks.campaigns.sweep import SweepOutcome

    def outcome(ok, errors):
        return SweepOutcome(Path("."), ok + len(errors), ok, len(errors), 0, Path("r"), 1.0, tuple(errors))

    bad = "ConfigError: a.net.xml: SUMO refused it: x"
    assert outcome(0, [bad, bad]).refused_input() == "a.net.xml: SUMO refused it: x: every run of the sweep failed on it"
    assert outcome(1, [bad]).refused_input() is None  # a run that worked: the input is not bad as such
    assert outcome(0, [bad, "SimulationError: SUMO crashed"]).refused_input() is None
    assert outcome(0, []).refused_input() is None
    assert "(and 1 other message(s))" in outcome(0, [bad, "ConfigError: b: c"]).refused_input()
