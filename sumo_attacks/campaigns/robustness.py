"""Whether the paper's verdicts survive small changes of the inputs the paper leaves uncertain.

For each perturbation (PERTURBATIONS: the IDM parameters +-5 %, a 0.1 s step instead of 0.033 s,
the attack onset +-0.5 s) the runs the claims depend on (the paper's own families among the
reproduction's experiments; the alternative readings feed no verdict) are run again on the
campaign executor (sumo_attacks/campaigns/executors.py) into DIR/robustness/<perturbation>/runs/,
the claims of sumo_attacks/reports/paper_claims.py are evaluated on them, and each claim's verdict
is compared with its verdict on the unperturbed runs in DIR/runs/. A claim survives when its
verdict (reproduced or not) is the same under every perturbation.

The IDM perturbation sets the scenario field `fleet.idm_scale`, which scales accel, decel, delta,
minGap and tau of every vType (EV-ACC, ICE-ACC and HDV alike; not the desired speed, the length or
the SUMO-only attributes: sumo_attacks.sumo.vehicle_types.SCALED_IDM_FIELDS). Every perturbation is
an ordinary setting, recorded in the run's run.json, so `sumo-attacks rerun` reproduces a perturbed
run; DIR/robustness/<perturbation>/perturbation.json says what was changed.
The perturbed runs keep no FCD (their metrics are computed before it is deleted).

Cost: 5 perturbations x the paper's 72 runs = 360 runs without devices or detectors.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from sumo_attacks.campaigns.executors import DEFAULT_RUN_TIMEOUT_S, error_text, make_executor
from sumo_attacks.campaigns.experiments import Experiment
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.reports.paper_claims import claims
from sumo_attacks.reports.paper_tables import Results, load_outcomes
from sumo_attacks.run.outputs import csv_text, json_text, write_text_atomic
from sumo_attacks.run.scenario import load_scenario
from sumo_attacks.sumo.vehicle_types import SCALED_IDM_FIELDS

#: the perturbed runs' folder, under the reproduction's DIR
ROBUSTNESS_DIR = "robustness"
#: column added to claims.csv
ROBUST_COLUMN = "robust"


@dataclass(frozen=True)
class Perturbation:
    """One change of the inputs: IDM parameters scaled, a step length, an onset shift."""

    name: str
    idm_scale: float = 1.0  # fleet.idm_scale: factor on SCALED_IDM_FIELDS of every vType [-]
    step_length_s: float | None = None  # SUMO step instead of the scenario's [s]
    onset_shift_s: float = 0.0  # attack window start moved by this much, its end kept [s]

    def settings(self, experiment: Experiment) -> dict:
        """The flat settings of the experiment's run under this perturbation (IDM scale, step, onset)."""
        out = dict(experiment.settings())
        if self.idm_scale != 1.0:
            out["fleet.idm_scale"] = self.idm_scale
        if self.step_length_s is not None:
            out["simulation.step_length_s"] = self.step_length_s
        if self.onset_shift_s:
            start, end = load_scenario(out["scenario"]).attack.window_s
            out["window"] = [start + self.onset_shift_s, end]
        return out


PERTURBATIONS = (
    Perturbation("idm+5%", idm_scale=1.05),
    Perturbation("idm-5%", idm_scale=0.95),
    Perturbation("step-0.1s", step_length_s=0.1),
    Perturbation("onset-0.5s", onset_shift_s=-0.5),
    Perturbation("onset+0.5s", onset_shift_s=0.5),
)


def perturbation(name: str) -> Perturbation:
    for p in PERTURBATIONS:
        if p.name == name:
            return p
    raise ConfigError("--robustness", name, f"unknown perturbation; expected one of {', '.join(p.name for p in PERTURBATIONS)}")


@dataclass(frozen=True)
class RobustnessTask:
    id: str  # the experiment id
    run_dir: str
    settings: dict
    perturbation: str

    @property
    def run_id(self) -> str:
        return f"{self.perturbation}/{self.id}"


@dataclass(frozen=True)
class RobustnessRecord:
    id: str
    perturbation: str
    first_collision_s: float | None
    error: str | None = None


def robustness_job(task: RobustnessTask) -> RobustnessRecord:
    """In a worker: one perturbed run; its FCD deleted once the metrics are written."""
    from sumo_attacks.run.runner import run_settings  # lazy: loads numpy, sumolib, traci

    try:
        result = run_settings(task.settings, Path(task.run_dir))
    except Exception as exc:  # noqa: BLE001 - reported per run; the other runs go on
        return RobustnessRecord(task.id, task.perturbation, None, error_text(exc))
    from sumo_attacks.run.fcd_metrics import FCD_FILES

    for name in FCD_FILES:
        (Path(task.run_dir) / name).unlink(missing_ok=True)
    return RobustnessRecord(task.id, task.perturbation, result.first_collision_s)


def robustness_failed(task: RobustnessTask, error: str) -> RobustnessRecord:
    return RobustnessRecord(task.id, task.perturbation, None, error)


@dataclass(frozen=True)
class ClaimRobustness:
    """One claim: its verdict on the reproduction's runs and under each perturbation
    (True reproduced, False not, None not evaluable or the claim not made from those runs)."""

    id: str
    verdict: bool | None
    perturbed: dict[str, bool | None] = field(default_factory=dict)
    measured: dict[str, str] = field(default_factory=dict)

    @property
    def survives(self) -> bool | None:
        """None when the claim has no verdict on the reproduction's runs."""
        if self.verdict is None:
            return None
        return all(v == self.verdict for v in self.perturbed.values())

    @property
    def flips_under(self) -> list[str]:
        return [p for p, v in self.perturbed.items() if v != self.verdict]

    def cell(self) -> str:
        """The claims.csv cell: yes, no (and under which perturbations), or empty."""
        if self.survives is None:
            return ""
        return "yes" if self.survives else "no: " + ", ".join(self.flips_under)


@dataclass(frozen=True)
class Robustness:
    claims: list[ClaimRobustness]
    perturbations: tuple[Perturbation, ...]
    records: list[RobustnessRecord]
    wall_time_s: float

    @property
    def failed(self) -> list[RobustnessRecord]:
        return [r for r in self.records if r.error]


def claim_verdicts(out_dir: Path, experiments: Sequence[Experiment], errors: dict[str, str] | None = None) -> dict[str, tuple]:
    """claim id -> (reproduced, measured) for the runs in DIR/runs/."""
    results = Results(load_outcomes(out_dir, experiments, errors))
    return {c.id: (c.reproduced, c.measured) for c in claims(results)}


def compare(base: dict[str, tuple], perturbed: dict[str, dict[str, tuple]]) -> list[ClaimRobustness]:
    """Per claim of base: its verdict under each perturbation (a claim the perturbed runs no longer
    make, e.g. an ordering of two collisions of which one is gone, counts as not the same verdict)."""
    out = []
    for cid, (verdict, _) in base.items():
        out.append(ClaimRobustness(
            cid, verdict,
            {p: got[cid][0] if cid in got else None for p, got in perturbed.items()},
            {p: got[cid][1] if cid in got else "claim not made from these runs" for p, got in perturbed.items()},
        ))
    return out


def check_robustness(
    out_dir: Path,
    experiments: Sequence[Experiment],
    *,
    perturbations: Sequence[Perturbation] = PERTURBATIONS,
    workers: int = 2,
    executor: str = "local",
    scheduler: str | None = None,
    run_timeout_s: float | None = DEFAULT_RUN_TIMEOUT_S,
) -> Robustness:
    """Rerun the paper-family experiments (whose unperturbed runs are in DIR/runs/) under each
    perturbation into DIR/robustness/<name>/runs/ and compare every claim's verdict."""
    started = time.perf_counter()
    out_dir = Path(out_dir)
    experiments = [e for e in experiments if e.family.paper]
    if not experiments:
        raise ConfigError("--robustness", "", "no experiment of the paper's own families to perturb")
    perturbations = tuple(perturbations)
    if not perturbations or len({p.name for p in perturbations}) != len(perturbations):
        raise ConfigError("--robustness", "", "expected at least one perturbation, each named once")
    tasks = []
    for p in perturbations:
        root = out_dir / ROBUSTNESS_DIR / p.name
        (root / "runs").mkdir(parents=True, exist_ok=True)
        write_text_atomic(root / "perturbation.json", json_text(dataclasses.asdict(p) | {"scaled_idm_fields": list(SCALED_IDM_FIELDS)}))
        tasks += [RobustnessTask(e.id, str(root / "runs" / e.id), p.settings(e), p.name) for e in experiments]
    engine = make_executor(executor, max(1, min(workers, len(tasks))), robustness_job, robustness_failed, scheduler, run_timeout_s)
    with engine:
        records = sorted(engine.map_unordered(tasks), key=lambda r: (r.perturbation, r.id))
    base = claim_verdicts(out_dir, experiments)
    perturbed = {}
    for p in perturbations:
        errors = {r.id: r.error for r in records if r.perturbation == p.name and r.error}
        perturbed[p.name] = claim_verdicts(out_dir / ROBUSTNESS_DIR / p.name, experiments, errors)
    return Robustness(compare(base, perturbed), perturbations, records, time.perf_counter() - started)


def _verdict_text(v: bool | None) -> str:
    return "reproduced" if v is True else "not reproduced" if v is False else "not evaluable"


def write_robustness(out_dir: Path, robustness: Robustness) -> dict[str, Path]:
    """DIR/robustness.csv (claim x perturbation) and the ROBUST_COLUMN added to DIR/claims.csv."""
    import csv

    out_dir = Path(out_dir)
    rows = [{"claim": c.id, "perturbation": p, "verdict": _verdict_text(c.perturbed[p]),
             "same_as_reproduction": "yes" if c.perturbed[p] == c.verdict else "no", "measured": c.measured[p]}
            for c in robustness.claims for p in c.perturbed]
    written = {"robustness": write_text_atomic(
        out_dir / "robustness.csv", csv_text(("claim", "perturbation", "verdict", "same_as_reproduction", "measured"), rows))}
    claims_csv = out_dir / "claims.csv"
    if claims_csv.is_file():
        with open(claims_csv, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            columns = [c for c in reader.fieldnames or () if c != ROBUST_COLUMN]
            table = list(reader)
        cells = {c.id: c.cell() for c in robustness.claims}
        for row in table:
            row[ROBUST_COLUMN] = cells.get(row["id"], "")
        written["claims"] = write_text_atomic(claims_csv, csv_text((*columns, ROBUST_COLUMN), table))
    return written
