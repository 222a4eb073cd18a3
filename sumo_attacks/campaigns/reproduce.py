"""Running the catalog: the whole reproduction (`reproduce`) and the beyond-the-paper runs (`run_beyond`).

Both run on the sweep's executor (sumo_attacks/campaigns/executors.py): one worker process per
simulation at a time, a crashed or hung run reported as failed while the others finish. Every
run goes through `run_settings`, into DIR/runs/<id>/.

`reproduce`: every run carries SUMO's SSM and energy devices and, except the alternative
readings, the detectors, so metrics.csv has the device columns and each run of the paper's
families its detection_summary.csv. With mitigation "collided" (the default), each run of the
six attacks of the paper's tables (TABLE_FAMILY) that collided is run again with the mitigation
(its consistency detector on the attacked vehicles) into DIR/mitigated/<id>/, queued as soon as
it has finished; "all" does so for every run of those six, "off" for none. A figure is queued as
soon as both its powertrains' runs are done, the beyond report's figure once every run and twin is
(in a worker, which has matplotlib loaded already); the report is written last.

`run_beyond`: every experiment with devices and detection into DIR/runs/<id>/ and (attacks) with
the mitigation into DIR/mitigated/<id>/.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from tqdm import tqdm

from sumo_attacks.campaigns.executors import DEFAULT_RUN_TIMEOUT_S, error_text, make_executor
from sumo_attacks.campaigns.progress import show_progress
from sumo_attacks.campaigns.experiments import BASELINE, POWERTRAINS, TABLE_FAMILY, Experiment, paper_experiments
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.reports import beyond_report as report_beyond
from sumo_attacks.reports import figures as figs
from sumo_attacks.reports import paper_report as report
from sumo_attacks.reports.paper_tables import load_outcomes
from sumo_attacks.run.outputs import json_text, write_text_atomic
from sumo_attacks.run.runner import run_settings

log = logging.getLogger(__name__)

MITIGATION_CHOICES = ("collided", "all", "off")


@dataclass(frozen=True)
class RunRecord:
    """What a worker reports back (small and picklable; the files are in run_dir)."""

    id: str
    run_dir: str
    first_collision_s: float | None
    wall_time_s: float
    error: str | None = None
    cpu_s: float = 0.0  # CPU time of the worker for this run (SUMO runs in-process through libsumo)
    mitigated: bool = False  # a mitigated twin (DIR/mitigated/<id>/)


@dataclass(frozen=True)
class ExperimentTask:
    """One run of an experiment: its flat settings and folder."""

    id: str
    run_dir: str
    settings: dict
    mitigated: bool = False

    @property
    def run_id(self) -> str:  # unique among a campaign's tasks (a twin shares its run's id)
        return f"{'mitigated' if self.mitigated else 'runs'}/{self.id}"


@dataclass(frozen=True)
class FigureTask:
    job: tuple  # (ev_dir, ice_dir, out_path, title): sumo_attacks.reports.figures.figure_jobs

    @property
    def run_id(self) -> str:
        return f"figures/{Path(self.job[2]).name}"


@dataclass(frozen=True)
class BeyondFigureTask:
    """The beyond report's figure (detection vs collision), drawn in a worker once every run is done."""

    out_dir: str

    @property
    def run_id(self) -> str:
        return f"figures/{report_beyond.FIGURE_NAME}"


@dataclass(frozen=True)
class FigureRecord:
    path: str | None  # None when the figure failed (logged; the report goes on) or has nothing to draw
    cpu_s: float
    beyond: bool = False  # the beyond report's figure (BeyondFigureTask)


#: reproduce's default FCD mode: gzipped where a figure reads it (only the attributes the figures
#: read), dropped elsewhere (about 7 MB in all)
FCD_AUTO = "auto"


def reproduce_fcd_mode(experiment: Experiment, mitigate: bool, fcd: str = FCD_AUTO) -> str:
    """keep|gzip|drop for one run of the reproduction; `auto`: gzip for the figures' runs, else drop."""
    if fcd != FCD_AUTO:
        return fcd
    return "gzip" if not mitigate and (experiment.family.key, experiment.scenario) in figs.FIGURES else "drop"


def reproduce_fcd_settings(experiment: Experiment, mitigate: bool, fcd: str = FCD_AUTO) -> dict:
    """The FCD settings of one run of the reproduction: `auto` keeps, for the figures' runs, an FCD of
    the figures' attributes (SUMO writes the full one at about twice the cost; the metrics, energy
    and severity never read it: run/live_fcd.py); keep|gzip|drop, the full FCD or none."""
    mode = reproduce_fcd_mode(experiment, mitigate, fcd)
    return {"fcd": mode, **({"fcd_attributes": "figures"} if fcd == FCD_AUTO and mode != "drop" else {})}


def reproduce_task(experiment: Experiment, out_dir: Path, mitigate: bool = False, fcd: str = FCD_AUTO) -> ExperimentTask:
    """A run of the reproduction: devices and detection (the alternative readings: devices only);
    the mitigated twin needs neither the devices nor the full detection, and pays for neither."""
    settings = {**experiment.settings(), "devices": not mitigate, "detection": experiment.family.paper,
                "mitigation": mitigate, "lean_mitigation": True, **reproduce_fcd_settings(experiment, mitigate, fcd)}
    folder = Path(out_dir) / ("mitigated" if mitigate else "runs") / experiment.id
    return ExperimentTask(experiment.id, str(folder), settings, mitigate)


def beyond_task(experiment: Experiment, out_dir: Path, mitigate: bool = False, fcd: str = "gzip") -> ExperimentTask:
    """A run of `sumo-attacks beyond`: devices and detection; the mitigated twin without the devices
    (only V_avg and collisions are compared)."""
    settings = {**experiment.settings(), "devices": not mitigate, "detection": True, "mitigation": mitigate, "fcd": fcd}
    folder = Path(out_dir) / ("mitigated" if mitigate else "runs") / experiment.id
    return ExperimentTask(experiment.id, str(folder), settings, mitigate)


def run_job(task: ExperimentTask | FigureTask | BeyondFigureTask) -> RunRecord | FigureRecord:
    """In a worker: one run (through run_settings) or one figure."""
    cpu = time.process_time()
    if isinstance(task, (FigureTask, BeyondFigureTask)):
        try:
            if isinstance(task, FigureTask):
                path = figs.plot_job(task.job)
            else:
                drawn = report_beyond.draw_figure(Path(task.out_dir))
                path = None if drawn is None else str(drawn)
        except Exception as exc:  # noqa: BLE001 - a figure that fails is logged; the report goes on
            log.warning("figure %s failed: %s", Path(task.run_id).name, error_text(exc))
            path = None
        return FigureRecord(path, time.process_time() - cpu, isinstance(task, BeyondFigureTask))
    started = time.perf_counter()
    try:
        result = run_settings(task.settings, Path(task.run_dir))
    except Exception as exc:  # noqa: BLE001 - reported per run; the campaign goes on and names the failure
        return RunRecord(task.id, task.run_dir, None, time.perf_counter() - started, error_text(exc),
                         time.process_time() - cpu, task.mitigated)
    return RunRecord(task.id, task.run_dir, result.first_collision_s, time.perf_counter() - started, None,
                     time.process_time() - cpu, task.mitigated)


def failed_job(task: ExperimentTask | FigureTask | BeyondFigureTask, error: str) -> RunRecord | FigureRecord:
    """A task whose worker died or timed out (the executors' `fail_fn`)."""
    if isinstance(task, (FigureTask, BeyondFigureTask)):
        log.warning("figure %s failed: %s", Path(task.run_id).name, error)
        return FigureRecord(None, 0.0, isinstance(task, BeyondFigureTask))
    for work in Path(task.run_dir).glob(".run-*"):  # the killed run's working folder (sumo_attacks/run/runner.py)
        shutil.rmtree(work, ignore_errors=True)
    return RunRecord(task.id, task.run_dir, None, 0.0, error, 0.0, task.mitigated)


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _check(out_dir: Path, experiments: Sequence[Experiment], workers: int | None) -> int:
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("--out", str(out_dir), "exists and is not a folder")
    if not experiments:
        raise ConfigError("experiments", "", "nothing to run")
    ids = [e.id for e in experiments]
    if len(set(ids)) != len(ids):
        raise ConfigError("experiments", "id", "duplicate experiment ids")
    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("--workers", str(workers), "expected at least 1")
    return workers


# --------------------------------------------------------------------------- the whole reproduction

def wants_mitigation(experiment: Experiment, record: RunRecord, mitigation: str) -> bool:
    """Whether the reproduction runs this experiment again with mitigation (paper attacks only)."""
    if mitigation == "off" or record.error or experiment.family.key not in TABLE_FAMILY.values():
        return False  # the six attacks of the paper's tables (not the baseline, other delays or alternative readings)
    return mitigation == "all" or record.first_collision_s is not None


@dataclass(frozen=True)
class Reproduction:
    out_dir: Path
    records: list[RunRecord]
    figures: list[str]
    report: Path
    wall_time_s: float
    cpu_s: float  # CPU time of all runs and figures, in whichever process they ran
    mitigated: list[RunRecord] = ()  # the mitigated twins (DIR/mitigated/<id>/)

    @property
    def failed(self) -> list[RunRecord]:
        return [r for r in self.records if r.error]


def reproduce(
    out_dir: Path,
    *,
    workers: int | None = None,
    experiments: Sequence[Experiment] | None = None,
    figures: bool = True,
    progress: bool = True,
    mitigation: str = "collided",
    executor: str = "local",
    scheduler: str | None = None,
    run_timeout_s: float | None = DEFAULT_RUN_TIMEOUT_S,
    fcd: str = FCD_AUTO,
) -> Reproduction:
    """Run the experiments (default: all of `paper_experiments()`), their mitigated twins (see
    the module docstring), draw the figures whose runs exist, and write DIR/report.md with every
    table as DIR/<table>.csv (and the beyond-the-paper tables, sumo_attacks/reports/beyond_report.py)."""
    started = time.perf_counter()
    out_dir = Path(out_dir)
    experiments = list(paper_experiments() if experiments is None else experiments)
    workers = _check(out_dir, experiments, workers)
    if mitigation not in MITIGATION_CHOICES:
        raise ConfigError("--mitigation", str(mitigation), f"expected one of {', '.join(MITIGATION_CHOICES)}")
    engine = make_executor(executor, min(workers, len(experiments)), run_job, failed_job, scheduler, run_timeout_s)
    by_id = {e.id: e for e in experiments}
    ids = set(by_id)
    wanted = [(key, scenario) for key, scenario in figs.FIGURES
              if all(f"{key}_{scenario}_{pt}" in ids for pt in POWERTRAINS)] if figures else []
    done: set[str] = set()
    beyond = BeyondFigureTask(str(out_dir))
    running = len(experiments)  # runs and twins queued and not yet finished

    def then(rec: RunRecord | FigureRecord) -> list:
        # a mitigated twin or a figure is queued as soon as its runs are done, so no worker idles at the
        # end; the beyond report's figure once every run and twin is
        nonlocal running
        if not isinstance(rec, RunRecord):
            return []
        running -= 1
        more: list = []
        if not rec.mitigated:
            if wants_mitigation(by_id[rec.id], rec, mitigation):
                more.append(reproduce_task(by_id[rec.id], out_dir, mitigate=True, fcd=fcd))
                running += 1
            if not rec.error:
                done.add(rec.id)
            more += figure_tasks()
        if running == 0:
            more.append(beyond)
        return more

    def figure_tasks() -> list:
        more = []
        for key, scenario in list(wanted):
            jobs = figs.figure_jobs(out_dir, done, ((key, scenario),))
            if jobs:
                wanted.remove((key, scenario))
                more.append(FigureTask(jobs[0]))
        return more

    (out_dir / "runs").mkdir(parents=True, exist_ok=True)
    records: dict[str, RunRecord] = {}
    twins: list[RunRecord] = []
    finished: dict[str, float] = {}  # figure path -> CPU s
    beyond_drawn: list[FigureRecord] = []  # the beyond figure's record, once drawn
    bar = tqdm(total=len(experiments), desc="reproduce", unit="run", file=sys.stderr, disable=not show_progress(progress), dynamic_ncols=True)
    try:
        with engine:
            for rec in engine.map_unordered([reproduce_task(e, out_dir, fcd=fcd) for e in experiments], then):
                if isinstance(rec, FigureRecord):
                    if rec.path is not None:
                        finished[rec.path] = rec.cpu_s
                    if rec.beyond:
                        beyond_drawn.append(rec)
                elif rec.mitigated:
                    twins.append(rec)
                else:
                    records[rec.id] = rec
                    bar.update(1)
    finally:
        bar.close()
    runs = [records[e.id] for e in experiments]
    drawn = figs.figure_files(out_dir) if figures else []
    outcomes = load_outcomes(out_dir, experiments, {r.id: r.error for r in runs if r.error})
    mitigated = sorted(twins, key=lambda r: r.id)
    cpu_s = sum(r.cpu_s for r in runs) + sum(r.cpu_s for r in mitigated) + sum(finished.values())
    wall = time.perf_counter() - started
    if beyond_drawn:  # drawn in a worker; else (the pool stopped early) the report draws it
        written = report.write_report(out_dir, outcomes, drawn, wall, beyond_figure=beyond_drawn[0].path, draw_beyond=False)
    else:
        written = report.write_report(out_dir, outcomes, drawn, wall)
    _write_timing(out_dir, workers, wall, runs, finished, mitigated)
    if "beyond:figure" in written:  # every figure file the run wrote is counted
        drawn = drawn + [str(written["beyond:figure"])]
    return Reproduction(out_dir, runs, drawn, written["report"], wall, cpu_s, mitigated)


def rewrite_report(out_dir: Path, experiments: Sequence[Experiment] | None = None) -> Path:
    """report.md and the CSVs again from the runs already in DIR (no simulation): the experiments whose
    run folders exist, the figures that exist. Returns the report's path."""
    out_dir = Path(out_dir)
    if not (out_dir / "runs").is_dir():
        raise ConfigError("--out", str(out_dir), "holds no runs/ folder of a reproduction")
    experiments = [e for e in (paper_experiments() if experiments is None else experiments)
                   if (out_dir / "runs" / e.id / "run.json").is_file()]
    if not experiments:
        raise ConfigError("--out", str(out_dir), "holds no finished run of the paper's experiments")
    outcomes = load_outcomes(out_dir, experiments)
    return report.write_report(out_dir, outcomes, figs.figure_files(out_dir))["report"]


def _write_timing(out_dir: Path, workers: int, wall_s: float, records: Sequence[RunRecord], figures_cpu: dict[str, float],
                  mitigated: Sequence[RunRecord] = ()) -> None:
    """DIR/reproduce.json: where the time went (wall and CPU per run, mitigated twin and figure)."""
    def entry(r: RunRecord) -> dict[str, Any]:
        return {"wall_s": round(r.wall_time_s, 3), "cpu_s": round(r.cpu_s, 3), "first_collision_s": r.first_collision_s, "error": r.error}

    data = {
        "workers": workers,
        "wall_time_s": round(wall_s, 3),
        "cpu_s": round(sum(r.cpu_s for r in records) + sum(r.cpu_s for r in mitigated) + sum(figures_cpu.values()), 3),
        "runs": {r.id: entry(r) for r in records},
        "mitigated": {r.id: entry(r) for r in mitigated},
        "figures": {Path(f).name: {"cpu_s": round(c, 3)} for f, c in figures_cpu.items()},
    }
    write_text_atomic(Path(out_dir) / "reproduce.json", json_text(data))


# --------------------------------------------------------------------------- beyond the paper

def run_beyond(out_dir: Path, experiments: Sequence[Experiment], *, workers: int = 2, mitigation: bool = True,
               progress: bool = True, executor: str = "local", scheduler: str | None = None,
               run_timeout_s: float | None = DEFAULT_RUN_TIMEOUT_S, fcd: str = "gzip") -> list[RunRecord]:
    """Every experiment into DIR/runs/<id>/ and (attacks) mitigated into DIR/mitigated/<id>/;
    the records sorted (runs first, then the twins, each by id)."""
    out_dir = Path(out_dir)
    experiments = list(experiments)
    workers = _check(out_dir, experiments, workers)
    tasks = [beyond_task(e, out_dir, fcd=fcd) for e in experiments]
    if mitigation:
        tasks += [beyond_task(e, out_dir, mitigate=True, fcd=fcd) for e in experiments if e.family.key != BASELINE.key]
    engine = make_executor(executor, min(workers, len(tasks)), run_job, failed_job, scheduler, run_timeout_s)
    records = []
    bar = tqdm(total=len(tasks), desc="beyond", unit="run", file=sys.stderr, disable=not show_progress(progress), dynamic_ncols=True)
    try:
        with engine:
            for rec in engine.map_unordered(tasks):
                records.append(rec)
                bar.update(1)
    finally:
        bar.close()
    return sorted(records, key=lambda r: (r.mitigated, r.id))
