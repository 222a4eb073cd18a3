"""Every number of the paper's tables judged: cell agreement, metric-change claims, fragile claims.

Pure, like paper_tables.py. The rules (stated again in report.md and docs/outputs.md):

- **Cell agreement.** A cell of baseline.csv or attack_performance.csv `agrees` with the paper when
  |ours - paper| <= max(CELL_REL_TOL x |paper|, CELL_ABS_TOL[metric]); a phase both print as '---'
  agrees, a phase only one of them prints as '---' does not; `n/a` when the run is missing.
- **Metric-change claims.** For each attack in the scenario of the paper's attack table, each
  powertrain, metric and attacked phase (during, post) where the paper prints both its attack and
  its baseline cell: the paper's change against its own baseline, and ours against our baseline
  run. A change is a direction (`+`, `-`, or `=` when |change| <= CELL_ABS_TOL[metric]) and a size;
  the claim is reproduced when the directions match and, for a change, ours is within a factor
  CHANGE_FACTOR of the paper's (0.5x to 2x).
- **Fragile.** A collision claim whose runs collide within FRAGILE_S of an edge of the attack
  window (60 s or 90 s) hangs on timing: a small change of the inputs can move the collision
  across the edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Iterable, Sequence

from sumo_attacks.campaigns.experiments import BASELINE, POWERTRAINS, SCENARIOS, TABLE_FAMILY
from sumo_attacks.core import paper_data as paper
from sumo_attacks.reports.paper_tables import ATTACK_LABEL, ATTACK_ORDER, METRIC_LABEL, METRICS, RISK_FAMILIES, Results

#: relative tolerance of a cell (5 %, as the baseline-level claim)
CELL_REL_TOL = 0.05
#: absolute floor of the tolerance, per metric: about the paper's printing precision and the
#: scatter of a steady ring's metrics (a VSD of 0.06 m/s is agreement with 0.02 m/s)
CELL_ABS_TOL = {"v_avg_mps": 0.10, "vsd_mean_mps": 0.05, "ssd_mean_m": 0.10, "thw_mean_s": 0.02}  # [m/s, m/s, m, s]
#: a measured change agrees in size with the paper's within this factor (either way)
CHANGE_FACTOR = 2.0
#: a collision this close to an edge of the attack window makes a claim fragile [s]
FRAGILE_S = 0.5
#: the attack window of the paper's runs [s]
WINDOW_S = (60.0, 90.0)
CHANGE_PHASES = ("during", "post")


def tolerance(metric: str, paper_value: float) -> float:
    """The agreement tolerance of one cell (same unit as the metric)."""
    return max(CELL_REL_TOL * abs(paper_value), CELL_ABS_TOL[metric])


def clean_zero(x: float | None, digits: int) -> float | None:
    """x rounded to `digits`, with -0.0 turned into 0.0 (a printed '-0.00' says nothing)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return None
    r = round(x, digits)
    return 0.0 if r == 0 else r


def judge_cell(metric: str, ours: float | None, theirs: float | None, run_exists: bool = True) -> dict:
    """abs_diff, rel_diff and agrees ('yes'/'no'/'n/a') of one cell."""
    if not run_exists:
        return {"abs_diff": None, "rel_diff": None, "agrees": "n/a"}
    if ours is None or theirs is None:
        return {"abs_diff": None, "rel_diff": None, "agrees": "yes" if ours is None and theirs is None else "no"}
    d = ours - theirs
    rel = d / abs(theirs) if theirs != 0 else None
    return {"abs_diff": clean_zero(d, 4), "rel_diff": clean_zero(rel, 4),
            "agrees": "yes" if abs(d) <= tolerance(metric, theirs) + 1e-12 else "no"}


def judged(rows: Iterable[dict], run_exists) -> list[dict]:
    """rows (with metric, ours, paper) with abs_diff, rel_diff and agrees added; run_exists(row) -> bool."""
    return [{**r, **judge_cell(r["metric"], r["ours"], r["paper"], run_exists(r))} for r in rows]


def agreement_counts(rows: Sequence[dict]) -> tuple[int, int]:
    """(cells that agree, cells judged) of a judged table."""
    judged_rows = [r for r in rows if r["agrees"] != "n/a"]
    return sum(r["agrees"] == "yes" for r in judged_rows), len(judged_rows)


# --------------------------------------------------------------------------- metric-change claims

def direction(change: float, metric: str) -> str:
    if abs(change) <= CELL_ABS_TOL[metric]:
        return "="
    return "+" if change > 0 else "-"


@dataclass(frozen=True)
class ChangeClaim:
    """The paper's change of one metric against its baseline, and ours."""

    attack: str
    scenario: str
    powertrain: str
    metric: str
    phase: str
    paper_change: float
    ours_change: float | None  # None: our attacked phase is invalid (collision) or a run is missing
    reproduced: bool | None

    @property
    def id(self) -> str:
        return f"change-{self.attack}-{self.powertrain}-{self.metric}-{self.phase}"

    @property
    def paper_direction(self) -> str:
        return direction(self.paper_change, self.metric)

    @property
    def ours_direction(self) -> str | None:
        return None if self.ours_change is None else direction(self.ours_change, self.metric)

    @property
    def text(self) -> str:
        d = {"+": "raises", "-": "lowers", "=": "leaves unchanged"}[self.paper_direction]
        size = "" if self.paper_direction == "=" else f" by {abs(self.paper_change):.2f}"
        return (f"{ATTACK_LABEL[self.attack]}, Scenario {self.scenario}, {self.powertrain.upper()}: "
                f"{d} {METRIC_LABEL[self.metric]} {self.phase}{size} against the baseline")

    @property
    def measured(self) -> str:
        if self.ours_change is None:
            return "phase invalid or run missing"
        return f"change {fmt(self.ours_change)} (paper {fmt(self.paper_change)})"


def fmt(x: float | None, digits: int = 2) -> str:
    """A signed number without '-0.00'; 'n/a' for None."""
    v = clean_zero(x, digits)
    return "n/a" if v is None else f"{v:+.{digits}f}"


def change_verdict(metric: str, paper_change: float, ours_change: float | None) -> bool | None:
    if ours_change is None:
        return None
    dp, do = direction(paper_change, metric), direction(ours_change, metric)
    if dp != do:
        return False
    if dp == "=":
        return True
    ratio = ours_change / paper_change
    return 1.0 / CHANGE_FACTOR <= ratio <= CHANGE_FACTOR


def change_claims(results: Results) -> list[ChangeClaim]:
    """One claim per attack, powertrain, metric and attacked phase where the paper prints both cells."""
    ptable, scen = paper.attack_table(), paper.attack_scenarios()
    if not results.has_family(BASELINE.key):
        return []
    out = []
    for attack in ATTACK_ORDER:
        key, s = TABLE_FAMILY[attack], scen[attack]
        if not results.has_family(key):
            continue
        for pt in POWERTRAINS:
            run, base = results.get(key, s, pt), results.get(BASELINE.key, s, pt)
            for m in METRICS:
                for ph in CHANGE_PHASES:
                    theirs = ptable[(attack, s, pt, ph, m)]
                    if theirs is None:
                        continue  # the paper prints '---': its collision claims cover this cell
                    pchange = theirs - paper.baseline(s, pt, ph, m)
                    a = run.value(ph, m) if run else None
                    b = base.value(ph, m) if base else None
                    ochange = None if a is None or b is None else a - b
                    out.append(ChangeClaim(attack, s, pt, m, ph, pchange, ochange, change_verdict(m, pchange, ochange)))
    return out


# --------------------------------------------------------------------------- the paper's own inconsistencies

def pre_phase_inconsistencies() -> list[str]:
    """Attack-table pre-phase cells that differ from the paper's own baseline (the same simulation before onset)."""
    ptable, scen = paper.attack_table(), paper.attack_scenarios()
    out = []
    for attack in ATTACK_ORDER:
        s = scen[attack]
        for pt in POWERTRAINS:
            for m in METRICS:
                v, b = ptable[(attack, s, pt, "pre", m)], paper.baseline(s, pt, "pre", m)
                if v is not None and abs(v - b) > 1e-9:
                    out.append(f"{ATTACK_LABEL[attack]} {s} {pt.upper()} pre {METRIC_LABEL[m]} {v:.2f} vs baseline {b:.2f}")
    return out


def repeated_stated_times() -> list[str]:
    """First-collision times the paper's text states for two different runs with the same value."""
    times = paper.collision_times()
    out = []
    for i, a in enumerate(times):
        for b in times[i + 1:]:
            if abs(a.time_s - b.time_s) < 1e-9 and (a.attack, a.powertrain) != (b.attack, b.powertrain):
                out.append(f"{ATTACK_LABEL[a.attack]} {a.scenario}/{a.powertrain.upper()} and {ATTACK_LABEL[b.attack]} "
                           f"{b.scenario}/{b.powertrain.upper()} both at {a.time_s:.2f} s")
    return out


# --------------------------------------------------------------------------- fragile claims

#: claim id -> (family keys, scenarios) whose collision times the claim rests on
def _claim_runs(cid: str) -> tuple[Sequence[str], Sequence[str]] | None:
    dpda = ("dpda-6s", "dpda-8s", "dpda-9s")
    table = {
        "dpda-iv": (dpda, ("IV",)), "dpda-others": (dpda, ("I", "II", "III")), "dpda-6s-order": (("dpda-6s",), ("IV",)),
        "dpda-monotone": (dpda, ("IV",)), "pa-none": (("pa",), SCENARIOS), "fa-iv": (("fa",), SCENARIOS),
        "fa-order": (("fa",), ("IV",)), "ba-all": (("ba",), SCENARIOS), "ba-order": (("ba",), ("I",)),
        "ava-none": (("ava",), SCENARIOS), "ma-none": (("ma-9s",), SCENARIOS),
        "ma-less-severe": (("ma-9s", "dpda-9s"), SCENARIOS),
    }
    if cid in table:
        return table[cid]
    if cid.startswith("risk-") and cid[5:] in RISK_FAMILIES:
        return RISK_FAMILIES[cid[5:]], SCENARIOS
    return None


def fragile_note(cid: str, results: Results, window_s: tuple[float, float] = WINDOW_S) -> str:
    """'' or which collisions sit within FRAGILE_S of a window edge, for the claim `cid`."""
    runs = _claim_runs(cid)
    if runs is None:
        return ""
    keys, scenarios = runs
    near = []
    for key in keys:
        for s in scenarios:
            for pt in POWERTRAINS:
                o = results.get(key, s, pt)
                if o is None or not o.collided:
                    continue
                for edge in window_s:
                    if abs(o.first_collision_s - edge) <= FRAGILE_S:
                        near.append(f"{key} {s}/{pt.upper()} at {o.first_collision_s:.3f} s, "
                                    f"{abs(o.first_collision_s - edge):.3f} s from the window edge {edge:g} s")
    return "; ".join(near)


def mark_fragile(claims_: Sequence, results: Results) -> list:
    """The claims with `fragile` filled in (dataclasses.replace)."""
    return [replace(c, fragile=fragile_note(c.id, results)) for c in claims_]
