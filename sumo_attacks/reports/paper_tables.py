"""The paper's tables regenerated from the runs: one Outcome per run, and the rows of each table.

Pure: the builders take Outcomes (read back from DIR/runs/<id>/ by `load_outcomes`) and return
rows; sumo_attacks/reports/paper_report.py renders them. The paper's numbers come from
`sumo_attacks.core.paper_data` (data/paper_results.toml).

Rules the tables apply (stated once here and again in report.md):
- a phase is invalid ('---') when it ends after the run's first collision (metrics.csv `valid`);
- risk class per powertrain: Low = no collision in any scenario, Variable = in some, High = in all
  (DPDA: a scenario counts as collided when any of its delays collided);
- EV-vs-ICE marks compare the fleet means over the during and post phases of all four scenarios
  where both the EV and the ICE run are valid (the pre phase when there is none, as for BA);
  post-attack recovery compares post-phase VSD and is 'not-evaluable' without a valid post phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

from sumo_attacks.campaigns.experiments import (
    ALTERNATIVE_OF, BASELINE, POWERTRAINS, SCENARIOS, TABLE_FAMILY, Experiment, family,
)
from sumo_attacks.core import paper_data as paper
from sumo_attacks.reports.run_folder import RunFolder

PHASES = ("pre", "during", "post")
METRICS = ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s")
METRIC_LABEL = {"v_avg_mps": "V_avg (m/s)", "vsd_mean_mps": "mean VSD (m/s)", "ssd_mean_m": "mean SSD (m)", "thw_mean_s": "THW (s)"}
MISSING = "---"
ATTACK_ORDER = ("dpda", "pa", "fa", "ba", "ava", "ma")
ATTACK_LABEL = {"dpda": "DPDA", "pa": "PA", "fa": "FA", "ba": "BA", "ava": "AVA", "ma": "MA"}
DPDA_FAMILIES = {6: "dpda-6s", 8: "dpda-8s", 9: "dpda-9s"}
#: the families whose collisions decide an attack's risk class
RISK_FAMILIES = {"dpda": ("dpda-6s", "dpda-8s", "dpda-9s"), "pa": ("pa",), "fa": ("fa",), "ba": ("ba",),
                 "ava": ("ava",), "ma": ("ma-9s",)}
#: a baseline or attack-table metric "agrees" with the paper within this relative difference
AGREEMENT_REL = 0.05


# --------------------------------------------------------------------------- outcomes

@dataclass(frozen=True)
class Outcome:
    """One finished run as the report needs it."""

    experiment: Experiment
    first_collision_s: float | None
    metrics: dict = field(default_factory=dict)  # (phase, metric) -> float
    valid: dict = field(default_factory=dict)  # phase -> bool
    first_pair: tuple[str, str] | None = None  # (collider, victim) of the first collision
    error: str | None = None

    @property
    def collided(self) -> bool:
        return self.first_collision_s is not None

    def value(self, phase: str, metric: str) -> float | None:
        """The metric, or None when the phase is invalid (the paper's '---') or missing."""
        if self.error or not self.valid.get(phase, False):
            return None
        v = self.metrics.get((phase, metric))
        return None if v is None or math.isnan(v) else v


def read_outcome(experiment: Experiment, run_dir: Path) -> Outcome:
    """An Outcome from a run folder (metrics.csv, collisions.csv, run.json); an error outcome when unfinished."""
    run = RunFolder(run_dir)
    if not run.finished:
        return Outcome(experiment, None, error=f"no finished run in {Path(run_dir)}")
    summary = run.summary
    first = (summary or {}).get("first_collision_s")
    if summary is None or summary.get("status", "ok") != "ok" or not (first is None or _is_number(first)):
        # a run.json that is not a finished run's (garbage, a failed run, a tampered time): not a run without collision
        return Outcome(experiment, None, error=f"{Path(run_dir) / 'run.json'}: not a finished run's record")
    metrics, valid = {}, {}
    try:
        for row in run.metrics:
            valid[row["phase"]] = row["valid"] == "true"
            for m in METRICS:
                metrics[(row["phase"], m)] = float(row[m]) if row[m] != "" else math.nan
    except (KeyError, TypeError, ValueError) as exc:
        return Outcome(experiment, None, error=f"{Path(run_dir) / 'metrics.csv'}: malformed ({exc})")
    return Outcome(experiment, first, metrics, valid, run.first_pair)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def load_outcomes(out_dir: Path, experiments: Sequence[Experiment], errors: dict[str, str] | None = None) -> list[Outcome]:
    errors = errors or {}
    out = []
    for e in experiments:
        if e.id in errors:
            out.append(Outcome(e, None, error=errors[e.id]))
        else:
            out.append(read_outcome(e, Path(out_dir) / "runs" / e.id))
    return out


class Results:
    """Outcomes indexed by (family key, scenario, powertrain)."""

    def __init__(self, outcomes: Iterable[Outcome]):
        self.outcomes = list(outcomes)
        self._by = {(o.experiment.family.key, o.experiment.scenario, o.experiment.powertrain): o for o in self.outcomes}

    def get(self, family_key: str, scenario: str, powertrain: str) -> Outcome | None:
        return self._by.get((family_key, scenario, powertrain))

    def has_family(self, family_key: str) -> bool:
        return any(k[0] == family_key for k in self._by)

    def family_keys(self) -> list[str]:
        seen = []
        for o in self.outcomes:
            if o.experiment.family.key not in seen:
                seen.append(o.experiment.family.key)
        return seen

    def collided_scenarios(self, family_keys: Sequence[str], powertrain: str) -> dict[str, bool | None]:
        """scenario -> collided in any of the families (None when no run of that scenario exists)."""
        out: dict[str, bool | None] = {}
        for s in SCENARIOS:
            runs = [self.get(k, s, powertrain) for k in family_keys]
            runs = [o for o in runs if o is not None and not o.error]
            out[s] = any(o.collided for o in runs) if runs else None
        return out


# --------------------------------------------------------------------------- small pure rules

def risk_class(collided: dict[str, bool | None]) -> str | None:
    """Low = no collision in any scenario, Variable = in some, High = in all. None if any is unknown."""
    values = list(collided.values())
    if not values or any(v is None for v in values):
        return None
    if all(values):
        return "high"
    if any(values):
        return "variable"
    return "low"


def cell(value: float | None, digits: int = 2) -> str:
    """A table cell: the number, or '---' for an invalid phase."""
    if value is None:
        return MISSING
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text  # no '-0.00'



def collision_cell(t: float | None) -> str:
    return "no" if t is None else f"{t:.2f} s"


def rel_diff(ours: float | None, theirs: float | None) -> float | None:
    if ours is None or theirs is None or theirs == 0:
        return None
    return (ours - theirs) / abs(theirs)


def md_table(headers: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(" --- " for _ in headers) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(str(c) for c in r) + " |")
    return "\n".join(lines)


def _fmt_time(t: float | None) -> str:
    return "none" if t is None else f"{t:.2f} s"


# --------------------------------------------------------------------------- table builders (rows)

def baseline_rows(results: Results) -> list[dict]:
    rows = []
    for s in SCENARIOS:
        for pt in POWERTRAINS:
            o = results.get(BASELINE.key, s, pt)
            for ph in PHASES:
                for m in METRICS:
                    ours = o.value(ph, m) if o else None
                    theirs = paper.baseline(s, pt, ph, m)
                    rows.append({"scenario": s, "powertrain": pt, "phase": ph, "metric": m, "ours": ours,
                                 "paper": theirs, "rel_diff": rel_diff(ours, theirs)})
    return rows


def dpda_collision_rows(results: Results) -> list[dict]:
    table = paper.dpda_collision_table()
    rows = []
    for delay, key in DPDA_FAMILIES.items():
        for s in SCENARIOS:
            ev, ice = results.get(key, s, "ev"), results.get(key, s, "ice")
            rows.append({
                "delay_s": delay, "scenario": s,
                "ev_first_collision_s": ev.first_collision_s if ev else None,
                "ice_first_collision_s": ice.first_collision_s if ice else None,
                "collided": bool((ev and ev.collided) or (ice and ice.collided)),
                "paper_collided": table[(delay, s)],
            })
    return rows


def attack_performance_rows(results: Results) -> list[dict]:
    ptable = paper.attack_table()
    scen = paper.attack_scenarios()
    rows = []
    for attack in ATTACK_ORDER:
        key, s = TABLE_FAMILY[attack], scen[attack]
        for pt in POWERTRAINS:
            o = results.get(key, s, pt)
            for ph in PHASES:
                for m in METRICS:
                    ours = o.value(ph, m) if o else None
                    theirs = ptable[(attack, s, pt, ph, m)]
                    rows.append({"attack": attack, "family": key, "scenario": s, "powertrain": pt, "phase": ph,
                                 "metric": m, "ours": ours, "paper": theirs})
    return rows


def collision_time_rows(results: Results) -> list[dict]:
    """Every run's first collision, with the paper's stated time where the text gives one."""
    stated = {}
    for c in paper.collision_times():
        key = {"dpda": DPDA_FAMILIES.get(int(c.params.get("delay_s", 6)), "dpda-6s")}.get(c.attack, TABLE_FAMILY[c.attack])
        stated[(key, c.scenario, c.powertrain)] = c.time_s
    rows = []
    for o in results.outcomes:
        e = o.experiment
        rows.append({
            "family": e.family.key, "attack": e.family.attack, "scenario": e.scenario, "powertrain": e.powertrain,
            "first_collision_s": o.first_collision_s,
            "collider": o.first_pair[0] if o.first_pair else "", "victim": o.first_pair[1] if o.first_pair else "",
            "paper_time_s": stated.get((e.family.key, e.scenario, e.powertrain)),
            "error": o.error or "",
        })
    return rows


def risk_rows(results: Results) -> list[dict]:
    prisk = paper.risk_classification()
    rows = []
    for attack in ATTACK_ORDER:
        keys = RISK_FAMILIES[attack]
        row = {"attack": attack, "families": "+".join(keys), "paper_class": prisk[attack].risk_class}
        for pt in POWERTRAINS:
            collided = results.collided_scenarios(keys, pt)
            row[f"{pt}_class"] = risk_class(collided)
            row[f"{pt}_collided"] = ",".join(s for s, c in collided.items() if c) or "none"
        rows.append(row)
    for key in ALTERNATIVE_OF.values():
        if not results.has_family(key):
            continue
        f = family(key)
        attack = f.attack
        row = {"attack": attack, "families": key, "paper_class": prisk[attack].risk_class}
        for pt in POWERTRAINS:
            collided = results.collided_scenarios((key,), pt)
            row[f"{pt}_class"] = risk_class(collided)
            row[f"{pt}_collided"] = ",".join(s for s, c in collided.items() if c) or "none"
        rows.append(row)
    return rows


def _paired_mean(results: Results, keys: Sequence[str], metric: str, phases: Sequence[str]) -> tuple[float, float] | None:
    ev_vals, ice_vals = [], []
    for key in keys:
        for s in SCENARIOS:
            ev, ice = results.get(key, s, "ev"), results.get(key, s, "ice")
            if not ev or not ice:
                continue
            for ph in phases:
                a, b = ev.value(ph, metric), ice.value(ph, metric)
                if a is not None and b is not None:
                    ev_vals.append(a)
                    ice_vals.append(b)
    if not ev_vals:
        return None
    return sum(ev_vals) / len(ev_vals), sum(ice_vals) / len(ice_vals)


def _marks(better_ev: bool | None) -> tuple[str, str]:
    if better_ev is None:
        return ("not-evaluable", "not-evaluable")
    return ("yes", "no") if better_ev else ("no", "yes")


def comparison_marks(results: Results, keys: Sequence[str]) -> dict[str, tuple[str, str]]:
    """The risk table's EV-vs-ICE columns for one attack: column -> (EV mark, ICE mark)."""
    out = {}
    for column, metric, higher_better in (("higher_average_speed", "v_avg_mps", True),
                                          ("greater_velocity_stability", "vsd_mean_mps", False),
                                          ("more_cohesive_platoon", "thw_mean_s", False)):
        pair = _paired_mean(results, keys, metric, ("during", "post")) or _paired_mean(results, keys, metric, ("pre",))
        out[column] = _marks(None if pair is None else (pair[0] > pair[1]) == higher_better and pair[0] != pair[1])
    # shorter time to collision: in the scenario the paper's table reports
    table_key = keys[0]
    scen = next((o.experiment.scenario for o in results.outcomes if o.experiment.family.key == table_key), None)
    attack = family(table_key).attack
    scen = paper.attack_scenarios().get(attack, scen)
    ev, ice = results.get(table_key, scen, "ev"), results.get(table_key, scen, "ice")
    te = ev.first_collision_s if ev else None
    ti = ice.first_collision_s if ice else None
    if te is None and ti is None:
        out["shorter_time_to_collision"] = ("no-collision", "no-collision")
    else:
        ev_first = ti is None or (te is not None and te < ti)
        out["shorter_time_to_collision"] = ("yes", "no") if ev_first else ("no", "yes")
    pair = _paired_mean(results, keys, "vsd_mean_mps", ("post",))
    out["post_attack_recovery"] = _marks(None if pair is None else pair[0] < pair[1])
    return out


def comparison_rows(results: Results) -> list[dict]:
    prisk = paper.risk_classification()
    rows = []
    for attack in ATTACK_ORDER:
        keys = (TABLE_FAMILY[attack],) + tuple(k for k in RISK_FAMILIES[attack] if k != TABLE_FAMILY[attack])
        ours = comparison_marks(results, keys)
        for column in paper.RISK_COLUMNS:
            for i, pt in enumerate(POWERTRAINS):
                rows.append({"attack": attack, "column": column, "powertrain": pt, "ours": ours[column][i],
                             "paper": prisk[attack].marks[(column, pt)]})
    return rows
