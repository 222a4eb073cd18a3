"""The paper's experiment list, and running it in parallel (one SUMO per worker process).

An Experiment is one run: a family (the attack with its parameters, e.g. "dpda-6s"), a paper
scenario ("I".."IV") and a powertrain. `paper_experiments()` is the paper's list plus the
alternative readings the report compares against (`ALTERNATIVES`). `run_experiments` runs any
list, each into DIR/runs/<id>/, on a process pool: libsumo holds one simulation per process, so
parallelism is processes, started by 'forkserver' (or 'spawn') and never by fork, which would
copy a live libsumo.

Every run carries SUMO's SSM and energy devices and, except the alternative readings, the
detectors (`sumo_attacks.campaigns.beyond.run_beyond_one`), so metrics.csv has the device
columns and each run of the paper's families its detection_summary.csv. With mitigation "collided" (the default), each run of
the six attacks of the paper's tables (TABLE_FAMILY) that collided is run again with the
mitigation (its consistency detector on the attacked vehicles) into DIR/mitigated/<id>/, as soon
as it has finished; "all" does so for every run of those six, "off" for none.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from sumo_attacks.core.errors import ConfigError, SimulationError

log = logging.getLogger(__name__)

SCENARIOS = ("I", "II", "III", "IV")
POWERTRAINS = ("ev", "ice")


@dataclass(frozen=True)
class Family:
    """An attack with fixed parameters, as the paper (or an alternative reading) runs it."""

    key: str  # "dpda-6s", "fa-hold": used in run ids and file names
    attack: str  # registered attack name
    params: tuple[tuple[str, Any], ...] = ()
    label: str = ""  # as the report prints it: "DPDA (6 s)"
    paper: bool = True  # False for an alternative reading the paper did not run
    reading: str = ""  # for alternatives: what is read differently, in one line

    @property
    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)


@dataclass(frozen=True)
class Experiment:
    family: Family
    scenario: str  # "I".."IV"
    powertrain: str  # "ev" | "ice"

    @property
    def id(self) -> str:
        return f"{self.family.key}_{self.scenario}_{self.powertrain}"

    def settings(self) -> dict[str, Any]:
        """The flat settings `sumo_attacks.api.run` takes."""
        return {
            "scenario": f"paper-{self.scenario}",
            "powertrain": self.powertrain,
            "attack": self.family.attack,
            **self.family.params_dict,
        }


BASELINE = Family("baseline", "none", (), "Baseline (no attack)")
PAPER_FAMILIES = (
    BASELINE,
    Family("dpda-6s", "dpda", (("delay_s", 6.0),), "DPDA (6 s)"),
    Family("dpda-8s", "dpda", (("delay_s", 8.0),), "DPDA (8 s)"),
    Family("dpda-9s", "dpda", (("delay_s", 9.0),), "DPDA (9 s)"),
    Family("pa", "pa", (("source_offset", 1),), "PA"),
    Family("fa", "fa", (("mode", "equation"),), "FA"),
    Family("ba", "ba", (("hidden", 2), ("max_gap_m", 50.0)), "BA"),
    Family("ava", "ava", (("k", 0.002), ("omega_radps", 1.0), ("form", "1+ksin")), "AVA"),
    Family("ma-9s", "ma", (("delay_s", 9.0), ("source_offset", 1)), "MA (9 s)"),
)
ALTERNATIVES = (
    Family("fa-hold", "fa", (("mode", "hold"),), "FA (hold)", paper=False,
           reading="FA as the prose describes it: the vehicle physically holds v(t~) (mode=hold)"),
    Family("pa-j2", "pa", (("source_offset", 2),), "PA (j = i-2)", paper=False,
           reading="PA source read from the example M~(3,1): j two vehicles ahead (source_offset=2)"),
    Family("ma-9s-j2", "ma", (("delay_s", 9.0), ("source_offset", 2)), "MA (9 s, j = i-2)", paper=False,
           reading="MA with the PA source of M~(3,1): j two vehicles ahead (source_offset=2)"),
)

#: the family of each attack that the paper's six-attack table reports
TABLE_FAMILY = {"dpda": "dpda-6s", "pa": "pa", "fa": "fa", "ba": "ba", "ava": "ava", "ma": "ma-9s"}
#: the alternative reading of each paper family, where the code has one
ALTERNATIVE_OF = {"fa": "fa-hold", "pa": "pa-j2", "ma-9s": "ma-9s-j2"}


def families(include_alternatives: bool = True) -> tuple[Family, ...]:
    return PAPER_FAMILIES + (ALTERNATIVES if include_alternatives else ())


def family(key: str) -> Family:
    for f in families():
        if f.key == key:
            return f
    raise ConfigError("experiments", "family", f"unknown experiment family {key!r} (known: {', '.join(f.key for f in families())})")


def paper_experiments(include_alternatives: bool = True) -> list[Experiment]:
    """Every run of the paper (baseline, DPDA 6/8/9 s, PA, FA, BA, AVA, MA 9 s in 4 scenarios x
    2 powertrains), then the alternative readings."""
    return [
        Experiment(f, scenario, powertrain)
        for f in families(include_alternatives)
        for scenario in SCENARIOS
        for powertrain in POWERTRAINS
    ]


def select(experiments: Sequence[Experiment], families_: Iterable[str] | None = None,
           scenarios: Iterable[str] | None = None) -> list[Experiment]:
    """A subset by family key and scenario (None keeps all)."""
    fam = set(families_) if families_ is not None else None
    scen = set(scenarios) if scenarios is not None else None
    return [e for e in experiments if (fam is None or e.family.key in fam) and (scen is None or e.scenario in scen)]


# --------------------------------------------------------------------------- running

@dataclass(frozen=True)
class RunRecord:
    """What a worker reports back (small and picklable; the files are in run_dir)."""

    id: str
    run_dir: str
    first_collision_s: float | None
    wall_time_s: float
    error: str | None = None
    cpu_s: float = 0.0  # CPU time of the worker for this run (SUMO runs in-process through libsumo)


MITIGATION_CHOICES = ("collided", "all", "off")


def _run_one(experiment: Experiment, run_dir: str, mitigate: bool = False) -> RunRecord:
    from sumo_attacks.campaigns.beyond import run_beyond_one

    started, cpu = time.perf_counter(), time.process_time()
    try:
        # devices + detection (the alternative readings: devices only); the mitigated twin needs
        # neither the devices nor the full detection, and pays for neither
        result = run_beyond_one(experiment.settings(), Path(run_dir), mitigate=mitigate, devices=not mitigate,
                                detection=experiment.family.paper, lean_mitigation=True)
    except Exception as exc:  # reported per run; the reproduction goes on and names the failure
        return RunRecord(experiment.id, run_dir, None, time.perf_counter() - started, f"{type(exc).__name__}: {exc}",
                         time.process_time() - cpu)
    return RunRecord(experiment.id, run_dir, result.first_collision_s, time.perf_counter() - started, None,
                     time.process_time() - cpu)


def _plot_timed(job: tuple) -> tuple[str | None, float]:
    """(figure path, CPU s); path None when the figure failed (logged, the report goes on)."""
    from sumo_attacks.reports.figures import plot_job

    cpu = time.process_time()
    try:
        path = plot_job(job)
    except Exception as exc:
        log.warning("figure %s failed: %s: %s", Path(job[2]).name, type(exc).__name__, exc)
        path = None
    return path, time.process_time() - cpu


def _context():
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(["sumo_attacks.run.runner", "sumo_attacks.api", "sumo_attacks.reports.figures", "matplotlib.pyplot",
                                    "sumo_attacks.campaigns.beyond", "sumo_attacks.run.detection", "sumo_attacks.run.mitigation",
                                    "sumo_attacks.run.devices"])
    return ctx


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run_experiments(
    experiments: Sequence[Experiment],
    out_dir: Path,
    *,
    workers: int | None = None,
    progress: bool = True,
    on_done: Callable[[RunRecord], None] | None = None,
    pool: ProcessPoolExecutor | None = None,
) -> list[RunRecord]:
    """Run every experiment into out_dir/runs/<id>/; returns the records in the given order.

    workers=1 runs in this process (no pool); otherwise a pool of `workers` processes (or the
    `pool` given, which stays open for the caller).
    """
    from tqdm import tqdm

    ids = [e.id for e in experiments]
    if len(set(ids)) != len(ids):
        raise ConfigError("experiments", "id", "duplicate experiment ids")
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise ConfigError("--workers", str(workers), "expected at least 1")
    runs = Path(out_dir) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    records: dict[str, RunRecord] = {}
    bar = tqdm(total=len(experiments), desc="reproduce", unit="run", file=sys.stderr, disable=not progress,
               dynamic_ncols=True)
    try:
        if pool is not None:
            _collect(pool, experiments, runs, records, bar, on_done)
        elif workers == 1 or len(experiments) <= 1:
            for e in experiments:
                rec = _run_one(e, str(runs / e.id))
                records[e.id] = rec
                bar.update(1)
                if on_done:
                    on_done(rec)
        else:
            with make_pool(min(workers, len(experiments))) as own:
                _collect(own, experiments, runs, records, bar, on_done)
    finally:
        bar.close()
    return [records[i] for i in ids]


def make_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool safe for libsumo: every worker a fresh process (forkserver or spawn)."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=_context())


def _collect(pool, experiments, runs: Path, records: dict, bar, on_done) -> None:
    # longest-first would not help: every run simulates the same 120 s
    futures = [pool.submit(_run_one, e, str(runs / e.id)) for e in experiments]
    for fut in as_completed(futures):
        try:
            rec = fut.result()
        except BrokenProcessPool as exc:  # a worker died (SUMO crashed hard): nothing else can finish
            raise SimulationError(f"a worker process died while running the experiments ({exc})") from None
        records[rec.id] = rec
        bar.update(1)
        if on_done:
            on_done(rec)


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
) -> Reproduction:
    """Run the experiments (default: all of `paper_experiments()`), their mitigated twins (see
    the module docstring), draw the figures whose runs exist, and write DIR/report.md with every
    table as DIR/<table>.csv (and the beyond-the-paper tables, sumo_attacks/reports/beyond_report.py)."""
    from sumo_attacks.reports import figures as figs
    from sumo_attacks.reports import paper_report as report

    started = time.perf_counter()
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("--out", str(out_dir), "exists and is not a folder")
    experiments = list(paper_experiments() if experiments is None else experiments)
    if not experiments:
        raise ConfigError("experiments", "", "nothing to run")
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise ConfigError("--workers", str(workers), "expected at least 1")
    if mitigation not in MITIGATION_CHOICES:
        raise ConfigError("--mitigation", str(mitigation), f"expected one of {', '.join(MITIGATION_CHOICES)}")
    by_id = {e.id: e for e in experiments}
    mitigated_dir = out_dir / "mitigated"
    finished: dict[str, float] = {}  # figure path -> CPU s
    if workers == 1:
        records = run_experiments(experiments, out_dir, workers=1, progress=progress)
        mitigated = [_run_one(by_id[r.id], str(mitigated_dir / r.id), True)
                     for r in records if wants_mitigation(by_id[r.id], r, mitigation)]
        ok = {r.id for r in records if not r.error}
        if figures:
            finished = dict(_plot_timed(j) for j in figs.figure_jobs(out_dir, ok))
    else:
        wanted = [(key, scenario) for key, scenario in figs.FIGURES
                  if all(f"{key}_{scenario}_{pt}" in {e.id for e in experiments} for pt in POWERTRAINS)] if figures else []
        done: set[str] = set()
        pending: list = []
        twins: list = []

        def draw_when_ready(rec: RunRecord) -> None:
            # a mitigated twin or a figure is queued as soon as its runs are done, so no worker idles at the end
            if wants_mitigation(by_id[rec.id], rec, mitigation):
                twins.append(pool.submit(_run_one, by_id[rec.id], str(mitigated_dir / rec.id), True))
            if not rec.error:
                done.add(rec.id)
            for key, scenario in list(wanted):
                jobs = figs.figure_jobs(out_dir, done, ((key, scenario),))
                if jobs:
                    wanted.remove((key, scenario))
                    pending.append(pool.submit(_plot_timed, jobs[0]))

        with make_pool(min(workers, len(experiments))) as pool:
            records = run_experiments(experiments, out_dir, progress=progress, pool=pool, on_done=draw_when_ready)
            finished = dict(f.result() for f in pending)
            try:
                mitigated = [f.result() for f in twins]
            except BrokenProcessPool as exc:
                raise SimulationError(f"a worker process died while running the mitigated twins ({exc})") from None
    finished = {f: c for f, c in finished.items() if f is not None}
    order = {figs.figure_name(k, s): i for i, (k, s) in enumerate(figs.FIGURES)}
    drawn = sorted(finished, key=lambda f: order.get(Path(f).name, len(order)))
    outcomes = report.load_outcomes(out_dir, experiments, {r.id: r.error for r in records if r.error})
    mitigated = sorted(mitigated, key=lambda r: r.id)
    cpu_s = sum(r.cpu_s for r in records) + sum(r.cpu_s for r in mitigated) + sum(finished.values())
    wall = time.perf_counter() - started
    written = report.write_report(out_dir, outcomes, drawn, wall)
    _write_timing(out_dir, workers, wall, records, finished, mitigated)
    return Reproduction(out_dir, records, drawn, written["report"], wall, cpu_s, mitigated)


def _write_timing(out_dir: Path, workers: int, wall_s: float, records: Sequence[RunRecord], figures_cpu: dict[str, float],
                  mitigated: Sequence[RunRecord] = ()) -> None:
    """DIR/reproduce.json: where the time went (wall and CPU per run, mitigated twin and figure)."""
    from sumo_attacks.run.outputs import json_text, write_text_atomic

    data = {
        "workers": workers,
        "wall_time_s": round(wall_s, 3),
        "cpu_s": round(sum(r.cpu_s for r in records) + sum(r.cpu_s for r in mitigated) + sum(figures_cpu.values()), 3),
        "runs": {r.id: {"wall_s": round(r.wall_time_s, 3), "cpu_s": round(r.cpu_s, 3),
                        "first_collision_s": r.first_collision_s, "error": r.error} for r in records},
        "mitigated": {r.id: {"wall_s": round(r.wall_time_s, 3), "cpu_s": round(r.cpu_s, 3),
                             "first_collision_s": r.first_collision_s, "error": r.error} for r in mitigated},
        "figures": {Path(f).name: {"cpu_s": round(c, 3)} for f, c in figures_cpu.items()},
    }
    write_text_atomic(Path(out_dir) / "reproduce.json", json_text(data))
