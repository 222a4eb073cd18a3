"""The reproduction report: every paper table regenerated from the runs, beside the paper's values.

Pure: the builders take Outcomes (one per run, read back from DIR/runs/<id>/ by `load_outcomes`)
and return rows; `write_report` renders them as DIR/report.md and one DIR/<table>.csv each.
The paper's numbers come from `sumo_attacks.core.paper_data` (data/paper_results.toml).

Rules the report applies (stated once here and again in report.md):
- a phase is invalid ('---') when it ends after the run's first collision (metrics.csv `valid`);
- risk class per powertrain: Low = no collision in any scenario, Variable = in some, High = in all
  (DPDA: a scenario counts as collided when any of its delays collided);
- EV-vs-ICE marks compare the fleet means over the during and post phases of all four scenarios
  where both the EV and the ICE run are valid (the pre phase when there is none, as for BA);
  post-attack recovery compares post-phase VSD and is 'not-evaluable' without a valid post phase.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

from sumo_attacks.core import paper_data as paper
from sumo_attacks.campaigns.experiments import (
    ALTERNATIVE_OF, BASELINE, POWERTRAINS, SCENARIOS, TABLE_FAMILY, Experiment, family,
)
from sumo_attacks.run.outputs import csv_text, write_text_atomic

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
    run_dir = Path(run_dir)
    if not (run_dir / "run.json").is_file():
        return Outcome(experiment, None, error=f"no finished run in {run_dir}")
    summary = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    metrics, valid = {}, {}
    with open(run_dir / "metrics.csv", newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            valid[row["phase"]] = row["valid"] == "true"
            for m in METRICS:
                metrics[(row["phase"], m)] = float(row[m]) if row[m] != "" else math.nan
    pair = None
    with open(run_dir / "collisions.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
        if rows:
            pair = (rows[0]["collider"], rows[0]["victim"])
    return Outcome(experiment, summary.get("first_collision_s"), metrics, valid, pair)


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
    return MISSING if value is None else f"{value:.{digits}f}"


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


# --------------------------------------------------------------------------- claims

@dataclass(frozen=True)
class Claim:
    id: str
    text: str
    reproduced: bool | None  # None: not evaluable from these runs
    measured: str
    hinges_on: str = ""
    alternative: str = ""


def _times(results: Results, key: str, scenarios: Sequence[str] = SCENARIOS) -> str:
    parts = []
    for s in scenarios:
        for pt in POWERTRAINS:
            o = results.get(key, s, pt)
            if o and o.collided:
                parts.append(f"{s}/{pt.upper()} {o.first_collision_s:.2f} s")
    return ", ".join(parts) or "no collision"


def _collided(results: Results, key: str, s: str, pt: str) -> bool | None:
    o = results.get(key, s, pt)
    return None if o is None or o.error else o.collided


def _all(values) -> bool | None:
    values = list(values)
    return None if any(v is None for v in values) or not values else all(values)


def _alt(results: Results, key: str, scenarios: Sequence[str] = SCENARIOS) -> str:
    alt = ALTERNATIVE_OF.get(key)
    if not alt or not results.has_family(alt):
        return ""
    f = family(alt)
    return f"{f.label} ({f.reading}): {_times(results, alt, scenarios)}"


def claims(results: Results) -> list[Claim]:
    out: list[Claim] = []
    has = results.has_family

    if has(BASELINE.key):
        worst = 0.0
        ok = []
        for s in SCENARIOS:
            for pt in POWERTRAINS:
                o = results.get(BASELINE.key, s, pt)
                for m in ("v_avg_mps", "thw_mean_s"):
                    d = rel_diff(o.value("pre", m) if o else None, paper.baseline(s, pt, "pre", m))
                    ok.append(d is not None and abs(d) <= AGREEMENT_REL)
                    if d is not None:
                        worst = max(worst, abs(d))
        out.append(Claim("baseline-level", f"Baseline pre-attack V_avg and THW (all 8 runs) within {AGREEMENT_REL:.0%} of the paper's table",
                         all(ok), f"largest relative difference {worst:.1%}"))
        ev_better = []
        for s in SCENARIOS:
            ev, ice = results.get(BASELINE.key, s, "ev"), results.get(BASELINE.key, s, "ice")
            if ev and ice:
                ev_better.append(ev.value("pre", "v_avg_mps") > ice.value("pre", "v_avg_mps")
                                 and ev.value("pre", "thw_mean_s") < ice.value("pre", "thw_mean_s"))
        out.append(Claim("baseline-ev-ice", "Baseline: EVs have higher V_avg and lower THW than ICE vehicles in every scenario",
                         bool(ev_better) and all(ev_better), f"{sum(ev_better)} of {len(ev_better)} scenarios"))
        order_ok = []
        measured = []
        for pt in POWERTRAINS:
            for m in ("vsd_mean_mps", "ssd_mean_m"):
                vals = {s: results.get(BASELINE.key, s, pt).value("pre", m) for s in SCENARIOS if results.get(BASELINE.key, s, pt)}
                if len(vals) == 4 and None not in vals.values():
                    order_ok.append(min(vals, key=vals.get) == "I" and max(vals, key=vals.get) == "IV")
                    measured.append(f"{pt.upper()} {m}: lowest {min(vals, key=vals.get)}, highest {max(vals, key=vals.get)}")
        settled = []
        for s in ("I", "III"):
            for pt in POWERTRAINS:
                o = results.get(BASELINE.key, s, pt)
                v = o.value("during", "vsd_mean_mps") if o else None
                if v is not None:
                    settled.append(f"{s}/{pt.upper()} {v:.2f} (paper {paper.baseline(s, pt, 'during', 'vsd_mean_mps'):.2f})")
        out.append(Claim("baseline-order", "Baseline: Scenario I has the lowest and Scenario IV the highest pre-phase VSD and SSD",
                         bool(order_ok) and all(order_ok), "; ".join(measured),
                         hinges_on="the simulator, not a parameter: how quickly the start-up oscillation of the standing "
                         "start dies out; during-phase VSD here " + ", ".join(settled)))

    if all(has(k) for k in DPDA_FAMILIES.values()):
        iv = _all(_collided(results, k, "IV", pt) for k in DPDA_FAMILIES.values() for pt in POWERTRAINS)
        out.append(Claim("dpda-iv", "DPDA collides in Scenario IV for both powertrains at 6, 8 and 9 s",
                         iv, "; ".join(f"{k}: {_times(results, k, ('IV',))}" for k in DPDA_FAMILIES.values())))
        others = [(k, s, pt) for k in DPDA_FAMILIES.values() for s in ("I", "II", "III") for pt in POWERTRAINS
                  if _collided(results, k, s, pt)]
        out.append(Claim("dpda-others", "DPDA causes no collision in Scenarios I-III at any delay", not others,
                         "collisions: " + (", ".join(f"{k} {s}/{pt.upper()} {results.get(k, s, pt).first_collision_s:.2f} s" for k, s, pt in others) or "none"),
                         hinges_on="the simulator, not an attack parameter: here SUMO integrates the IDM and the attacked vehicle is "
                         "commanded through setSpeed with one step of latency, the paper integrates its own kinematic "
                         "update; the Scenario II collisions come late in the window (after 84 s), where small timing "
                         "differences decide whether the gap closes before 90 s"))
        ev6, ice6 = results.get("dpda-6s", "IV", "ev"), results.get("dpda-6s", "IV", "ice")
        if ev6 and ice6 and ev6.collided and ice6.collided:
            out.append(Claim("dpda-6s-order", "DPDA 6 s, Scenario IV: ICE collides before EV (paper 80.23 s vs 85.73 s)",
                             ice6.first_collision_s < ev6.first_collision_s,
                             f"EV {ev6.first_collision_s:.2f} s, ICE {ice6.first_collision_s:.2f} s"))
        mono = []
        meas = []
        for pt in POWERTRAINS:
            t = [results.get(k, "IV", pt).first_collision_s if results.get(k, "IV", pt) else None for k in DPDA_FAMILIES.values()]
            meas.append(f"{pt.upper()} 6/8/9 s: " + "/".join(_fmt_time(x) for x in t))
            mono.append(None not in t and t[1] < t[0] and t[2] < t[0])
        out.append(Claim("dpda-monotone", "DPDA: 8 s and 9 s delays collide earlier than 6 s in Scenario IV", all(mono), "; ".join(meas),
                         hinges_on="no interpretation choice (DPDA's equation is unambiguous): the simulated dynamics, "
                         "as for dpda-others"))

    def no_collision_claim(cid: str, key: str, text: str, hinges: str = "") -> None:
        if not has(key):
            return
        collided = [(s, pt) for s in SCENARIOS for pt in POWERTRAINS if _collided(results, key, s, pt)]
        out.append(Claim(cid, text, not collided, _times(results, key), hinges_on=hinges if collided else "",
                         alternative=_alt(results, key) if collided else ""))

    no_collision_claim("pa-none", "pa", "PA causes no collision in any scenario for either powertrain",
                       "which vehicle j is the PA source: the text's 'immediate predecessor' (source_offset=1, default) "
                       "or the example M~(3,1), vehicle 3 receiving vehicle 1's information (source_offset=2)")

    if has("fa"):
        iv = [_collided(results, "fa", "IV", pt) for pt in POWERTRAINS]
        others = [(s, pt) for s in ("I", "II", "III") for pt in POWERTRAINS if _collided(results, "fa", s, pt)]
        ok = all(iv) and not others
        out.append(Claim("fa-iv", "FA collides in Scenario IV for both powertrains (ICE 75.8 s, EV 80.23 s) and nowhere else",
                         ok, _times(results, "fa"),
                         hinges_on="" if ok else "FA's equation (IDM own-speed input frozen at v(t~), mode=equation, default) "
                         "versus its prose (the vehicle physically holds v(t~), mode=hold)",
                         alternative="" if ok else _alt(results, "fa")))
        ev, ice = results.get("fa", "IV", "ev"), results.get("fa", "IV", "ice")
        if ev and ice and (ev.collided or ice.collided):
            out.append(Claim("fa-order", "FA, Scenario IV: ICE collides before EV",
                             ice.collided and (not ev.collided or ice.first_collision_s < ev.first_collision_s),
                             _times(results, "fa", ("IV",))))
        elif has("fa-hold"):
            evh, iceh = results.get("fa-hold", "IV", "ev"), results.get("fa-hold", "IV", "ice")
            out.append(Claim("fa-order", "FA, Scenario IV: ICE collides before EV", None,
                             "mode=equation: no collision in IV",
                             hinges_on="FA mode", alternative=f"FA (hold): {_times(results, 'fa-hold', ('IV',))}"))

    if has("ba"):
        allc = _all(_collided(results, "ba", s, pt) for s in SCENARIOS for pt in POWERTRAINS)
        out.append(Claim("ba-all", "BA collides in every scenario for both powertrains", allc, _times(results, "ba")))
        ev, ice = results.get("ba", "I", "ev"), results.get("ba", "I", "ice")
        if ev and ice and ev.collided and ice.collided:
            out.append(Claim("ba-order", "BA, Scenario I: EV collides before ICE (paper 63.03 s vs 88.83 s, 25.8 s apart)",
                             ev.first_collision_s < ice.first_collision_s,
                             f"EV {ev.first_collision_s:.2f} s, ICE {ice.first_collision_s:.2f} s, "
                             f"{ice.first_collision_s - ev.first_collision_s:.1f} s apart"))

    no_collision_claim("ava-none", "ava", "AVA causes no collision in any scenario for either powertrain",
                       "AVA's G form and omega (the paper gives k = 0.002 but not the angular rate)")
    no_collision_claim("ma-none", "ma-9s", "MA (9 s) causes no collision in any scenario for either powertrain",
                       "the PA source j inside MA (source_offset=1 default, 2 for the reading of M~(3,1)); "
                       "neither reading gives the paper's collision-free MA here")
    if has("ma-9s") and has("dpda-9s"):
        ma = sum(bool(_collided(results, "ma-9s", s, pt)) for s in SCENARIOS for pt in POWERTRAINS)
        dp = sum(bool(_collided(results, "dpda-9s", s, pt)) for s in SCENARIOS for pt in POWERTRAINS)
        out.append(Claim("ma-less-severe", "MA (9 s) is less severe than DPDA (9 s) alone: fewer collided runs",
                         ma < dp, f"collided runs of 8: MA {ma}, DPDA 9 s {dp}"))

    rows = risk_rows(results) if all(has(k) for keys in RISK_FAMILIES.values() for k in keys) else []
    for r in rows:
        if r["families"] != "+".join(RISK_FAMILIES[r["attack"]]):
            continue
        ok = r["ev_class"] == r["paper_class"] and r["ice_class"] == r["paper_class"]
        alt_key = ALTERNATIVE_OF.get(TABLE_FAMILY[r["attack"]])
        alt_row = next((a for a in rows if a["families"] == alt_key), None)
        alt = (f"{family(alt_key).label}: EV {alt_row['ev_class']}, ICE {alt_row['ice_class']}" if alt_row and not ok else "")
        out.append(Claim(f"risk-{r['attack']}", f"{ATTACK_LABEL[r['attack']]} is a {r['paper_class']}-risk attack",
                         ok, f"EV {r['ev_class']} (collided in {r['ev_collided']}), ICE {r['ice_class']} (collided in {r['ice_collided']})",
                         alternative=alt))
    if rows:
        comp = comparison_rows(results)
        differ = [r for r in comp if r["ours"] != r["paper"]]
        out.append(Claim("ev-ice-table", "The EV-vs-ICE marks of the paper's risk table (EVs faster, steadier, more cohesive, recovering better)",
                         not differ, f"{len(comp) - len(differ)} of {len(comp)} marks agree"
                         + ("; differing: " + ", ".join(f"{ATTACK_LABEL[r['attack']]} {r['column']} {r['powertrain'].upper()} ours {r['ours']} paper {r['paper']}" for r in differ) if differ else ""),
                         hinges_on="the time-to-collision and recovery marks follow the collisions above" if differ else ""))
    return out


# --------------------------------------------------------------------------- rendering

def _render_baseline(rows: list[dict]) -> str:
    idx = {(r["scenario"], r["powertrain"], r["phase"], r["metric"]): r for r in rows}
    body = []
    for s in SCENARIOS:
        for m in METRICS:
            line = [s, METRIC_LABEL[m]]
            for pt in POWERTRAINS:
                for ph in PHASES:
                    r = idx[(s, pt, ph, m)]
                    line.append(f"{cell(r['ours'])} ({cell(r['paper'])})")
            body.append(line)
    heads = ["Scenario", "Metric"] + [f"{pt.upper()} {ph}" for pt in POWERTRAINS for ph in PHASES]
    return md_table(heads, body)


def _render_dpda(rows: list[dict]) -> str:
    body = []
    for delay in DPDA_FAMILIES:
        line = [f"{delay}"]
        for s in SCENARIOS:
            r = next(x for x in rows if x["delay_s"] == delay and x["scenario"] == s)
            ours = "Yes" if r["collided"] else "No"
            if r["collided"]:
                ours = f"**Yes** (EV {collision_cell(r['ev_first_collision_s'])}, ICE {collision_cell(r['ice_first_collision_s'])})"
            line.append(f"{ours} ({'Yes' if r['paper_collided'] else 'No'})")
        body.append(line)
    return md_table(["Delay (s)"] + SCENARIOS_LIST, body)


SCENARIOS_LIST = list(SCENARIOS)


def _render_performance(rows: list[dict]) -> str:
    idx = {(r["attack"], r["powertrain"], r["phase"], r["metric"]): r for r in rows}
    scen = {r["attack"]: r["scenario"] for r in rows}
    body = []
    for attack in ATTACK_ORDER:
        for m in METRICS:
            line = [ATTACK_LABEL[attack], scen[attack], METRIC_LABEL[m]]
            for pt in POWERTRAINS:
                for ph in PHASES:
                    r = idx[(attack, pt, ph, m)]
                    line.append(f"{cell(r['ours'])} ({cell(r['paper'])})")
            body.append(line)
    heads = ["Attack", "Scenario", "Metric"] + [f"{pt.upper()} {ph}" for pt in POWERTRAINS for ph in PHASES]
    return md_table(heads, body)


def _render_collisions(rows: list[dict], family_order: Sequence[str]) -> str:
    idx = {(r["family"], r["scenario"], r["powertrain"]): r for r in rows}
    body = []
    for key in family_order:
        line = [family(key).label]
        for s in SCENARIOS:
            for pt in POWERTRAINS:
                r = idx.get((key, s, pt))
                if r is None:
                    line.append("")
                    continue
                text = "error" if r["error"] else collision_cell(r["first_collision_s"])
                if r["paper_time_s"] is not None:
                    text += f" (paper {r['paper_time_s']:.2f} s)"
                line.append(text)
        body.append(line)
    return md_table(["Experiment"] + [f"{s} {pt.upper()}" for s in SCENARIOS for pt in POWERTRAINS], body)


def _render_risk(rows: list[dict]) -> str:
    body = []
    for r in rows:
        label = ATTACK_LABEL[r["attack"]] if "+" in r["families"] or r["families"] in TABLE_FAMILY.values() else family(r["families"]).label
        body.append([label, r["families"], str(r["ev_class"]), r["ev_collided"], str(r["ice_class"]), r["ice_collided"], r["paper_class"]])
    return md_table(["Attack", "Runs", "EV class", "EV collided in", "ICE class", "ICE collided in", "Paper class"], body)


MARK_TEXT = {"yes": "✓", "no": "", "no-collision": "---", "not-evaluable": "×"}


def _render_comparison(rows: list[dict]) -> str:
    idx = {(r["attack"], r["column"], r["powertrain"]): r for r in rows}
    body = []
    for attack in ATTACK_ORDER:
        line = [ATTACK_LABEL[attack]]
        for column in paper.RISK_COLUMNS:
            for pt in POWERTRAINS:
                r = idx[(attack, column, pt)]
                line.append(f"{MARK_TEXT[r['ours']]} ({MARK_TEXT[r['paper']]})")
        body.append(line)
    heads = ["Attack"] + [f"{c.replace('_', ' ')} {pt.upper()}" for c in paper.RISK_COLUMNS for pt in POWERTRAINS]
    return md_table(heads, body)


def _verdict(c: Claim) -> str:
    return {True: "reproduced", False: "**not reproduced**", None: "not evaluable"}[c.reproduced]


def _render_claims(cs: list[Claim]) -> str:
    lines = []
    for c in cs:
        line = f"- **{c.id}** — {c.text}: {_verdict(c)}. Measured: {c.measured}."
        if c.reproduced is not True and c.hinges_on:
            line += f" Hinges on: {c.hinges_on}."
        if c.reproduced is not True and c.alternative:
            line += f" Alternative reading: {c.alternative}."
        lines.append(line)
    return "\n".join(lines)


TABLE_COLUMNS = {
    "baseline": ("scenario", "powertrain", "phase", "metric", "ours", "paper", "rel_diff"),
    "dpda_collisions": ("delay_s", "scenario", "ev_first_collision_s", "ice_first_collision_s", "collided", "paper_collided"),
    "attack_performance": ("attack", "family", "scenario", "powertrain", "phase", "metric", "ours", "paper"),
    "collision_times": ("family", "attack", "scenario", "powertrain", "first_collision_s", "collider", "victim", "paper_time_s", "error"),
    "risk_classification": ("attack", "families", "ev_class", "ev_collided", "ice_class", "ice_collided", "paper_class"),
    "ev_ice_comparison": ("attack", "column", "powertrain", "ours", "paper"),
    "claims": ("id", "text", "verdict", "measured", "hinges_on", "alternative"),
}


def _csv(columns: Sequence[str], rows: Iterable[dict]) -> str:
    def clean(row: dict) -> dict:
        return {k: (MISSING if row.get(k) is None and k in ("ours", "paper") else ("" if row.get(k) is None else row.get(k))) for k in columns}
    return csv_text(columns, (clean(r) for r in rows))


def build_tables(results: Results) -> dict[str, list[dict]]:
    """Every table the results allow: name -> rows."""
    tables: dict[str, list[dict]] = {}
    has = results.has_family
    if has(BASELINE.key):
        tables["baseline"] = baseline_rows(results)
    if all(has(k) for k in DPDA_FAMILIES.values()):
        tables["dpda_collisions"] = dpda_collision_rows(results)
    if all(has(k) for k in TABLE_FAMILY.values()):
        tables["attack_performance"] = attack_performance_rows(results)
    tables["collision_times"] = collision_time_rows(results)
    if all(has(k) for keys in RISK_FAMILIES.values() for k in keys):
        tables["risk_classification"] = risk_rows(results)
        tables["ev_ice_comparison"] = comparison_rows(results)
    cs = claims(results)
    tables["claims"] = [{"id": c.id, "text": c.text, "verdict": _verdict(c).strip("*"), "measured": c.measured,
                         "hinges_on": c.hinges_on, "alternative": c.alternative} for c in cs]
    return tables


def render_markdown(results: Results, tables: dict[str, list[dict]], figures: Sequence[str] = (), wall_time_s: float | None = None,
                    beyond: str = "") -> str:
    """The report; `beyond` is the markdown of the beyond-the-paper sections (report_beyond.render_sections)."""
    cs = claims(results)
    done = sum(c.reproduced is True for c in cs)
    parts = [
        "# Reproduction of the seed paper's tables",
        "",
        f"{len(results.outcomes)} runs ({sum(1 for o in results.outcomes if o.error)} failed)"
        + (f", {wall_time_s:.1f} s wall" if wall_time_s is not None else "")
        + f". Claims reproduced: {done} of {len(cs)}.",
        "",
        "Each cell is `ours (paper)`; `---` is a phase that ends after the run's first collision (invalid, as in the paper).",
        "The runs are in `runs/<id>/` (fcd.xml, metrics.csv, collisions.csv, run.json); every table is also a CSV beside this file.",
        "",
    ]
    fam_rows = []
    for key in results.family_keys():
        f = family(key)
        params = ", ".join(f"{k}={v!r}" for k, v in f.params) or "-"
        fam_rows.append([f"`{key}`", f.label, f"`{f.attack}`", params, "paper" if f.paper else f"alternative: {f.reading}"])
    parts += ["## Experiments", "", "Each family runs in Scenarios I-IV with EV-ACC and ICE-ACC fleets; attack window 60-90 s.", "",
              md_table(["Family", "Label", "Attack", "Parameters", "Source"], fam_rows), ""]
    failed = [o for o in results.outcomes if o.error]
    if failed:
        parts += ["## Failed runs", ""] + [f"- {o.experiment.id}: {o.error}" for o in failed] + [""]
    if "baseline" in tables:
        parts += ["## Baseline (no attack)", "", _render_baseline(tables["baseline"]), ""]
    if "dpda_collisions" in tables:
        parts += ["## DPDA collision status", "", "Bold: a collision in at least one powertrain (first-collision times in brackets). The paper's table does not split by powertrain.", "",
                  _render_dpda(tables["dpda_collisions"]), ""]
    if "attack_performance" in tables:
        parts += ["## The six attacks (the paper's table scenario for each)", "", _render_performance(tables["attack_performance"]), ""]
    parts += ["## First collision of every run", "", "`no`: no collision in 120 s. Paper times are those the text states.", "",
              _render_collisions(tables["collision_times"], results.family_keys()), ""]
    if "risk_classification" in tables:
        parts += ["## Risk classification", "",
                  "Per powertrain: Low = no collision in any scenario, Variable = in some, High = in all "
                  "(DPDA: a scenario counts when any of its three delays collided). Rows below the six are the alternative readings.", "",
                  _render_risk(tables["risk_classification"]), ""]
        parts += ["## EV versus ICE", "",
                  "✓ marks the better powertrain, as in the paper's risk table (`ours (paper)`; --- no collision, × not evaluable). "
                  "Speed, stability (VSD) and cohesion (THW): fleet means over the valid during and post phases of all four "
                  "scenarios (DPDA: all three delays; the pre phase when none is valid, as for BA); time to collision: the paper's table scenario; "
                  "recovery: post-phase VSD.", "",
                  _render_comparison(tables["ev_ice_comparison"]), ""]
    parts += ["## The paper's claims", "", _render_claims(cs), ""]
    if beyond:
        parts += ["# Beyond the paper", "",
                  "Every run above also carried SUMO's SSM device on its attacked vehicles and SUMO's energy models, and "
                  "every run of the paper's families the detectors; each run of the six attacks of the paper's tables that "
                  "collided was run again with the mitigation (`mitigated/<id>/`). See docs/beyond.md.", "", beyond.strip("\n"), ""]
    if figures:
        parts += ["## Figures", ""] + [f"- [{Path(f).name}](figures/{Path(f).name})" for f in figures] + [""]
    return "\n".join(parts)


def write_report(out_dir: Path, outcomes: Sequence[Outcome], figures: Sequence[str] = (), wall_time_s: float | None = None) -> dict[str, Path]:
    """DIR/report.md and DIR/<table>.csv; returns name -> path of every file written."""
    out_dir = Path(out_dir)
    results = Results(outcomes)
    tables = build_tables(results)
    written = {}
    for name, rows in tables.items():
        written[name] = write_text_atomic(out_dir / f"{name}.csv", _csv(TABLE_COLUMNS[name], rows))
    beyond = ""
    if (out_dir / "runs").is_dir():
        from sumo_attacks.reports import beyond_report as report_beyond

        extra = report_beyond.write_beyond_report(out_dir)
        written.update({f"beyond:{k}": v for k, v in extra.items()})
        figure = f"figures/{report_beyond.FIGURE_NAME}" if "figure" in extra else None
        beyond = report_beyond.render_sections(out_dir, figure=figure, heading_level=2)
    written["report"] = write_text_atomic(out_dir / "report.md", render_markdown(results, tables, figures, wall_time_s, beyond))
    return written
