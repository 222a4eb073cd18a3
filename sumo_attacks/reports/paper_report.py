"""The reproduction report: every paper table regenerated from the runs, beside the paper's values.

`write_report` renders the tables (sumo_attacks/reports/paper_tables.py) and the claims
(sumo_attacks/reports/paper_claims.py) as DIR/report.md and one DIR/<table>.csv each, and appends
the beyond-the-paper sections (sumo_attacks/reports/beyond_report.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

from sumo_attacks.campaigns.experiments import BASELINE, POWERTRAINS, SCENARIOS, TABLE_FAMILY, family
from sumo_attacks.core import paper_data as paper
from sumo_attacks.reports import beyond_report as report_beyond
from sumo_attacks.reports import beyond_tables
from sumo_attacks.reports import fit_report
from sumo_attacks.reports import paper_context as context
from sumo_attacks.reports import paper_judgement as judge
from sumo_attacks.reports.paper_claims import Claim, claims
from sumo_attacks.reports.paper_tables import (
    ATTACK_LABEL, ATTACK_ORDER, DPDA_FAMILIES, METRIC_LABEL, METRICS, MISSING, PHASES, RISK_FAMILIES, Outcome, Results,
    attack_performance_rows, baseline_rows, cell, collision_cell, collision_time_rows, comparison_rows, dpda_collision_rows,
    md_table, risk_rows,
)
from sumo_attacks.run.outputs import csv_text, write_text_atomic

def _judged_cell(r: dict) -> str:
    """`ours (paper)`, with ✗ when the cell does not agree within the tolerance; n/a¹ without a run."""
    if r.get("agrees") == "n/a":
        return f"n/a¹ ({cell(r['paper'])})"
    mark = " ✗" if r.get("agrees") == "no" else ""
    return f"{cell(r['ours'])} ({cell(r['paper'])}){mark}"


def _render_baseline(rows: list[dict]) -> str:
    idx = {(r["scenario"], r["powertrain"], r["phase"], r["metric"]): r for r in rows}
    body = []
    for s in SCENARIOS:
        for m in METRICS:
            line = [s, METRIC_LABEL[m]]
            for pt in POWERTRAINS:
                for ph in PHASES:
                    r = idx[(s, pt, ph, m)]
                    line.append(_judged_cell(r))
            body.append(line)
    heads = ["Scenario", "Metric"] + [f"{pt.upper()} {ph}" for pt in POWERTRAINS for ph in PHASES]
    return md_table(heads, body)


def _render_dpda(rows: list[dict]) -> str:
    body = []
    for delay in DPDA_FAMILIES:
        line = [f"{delay}"]
        for s in SCENARIOS:
            r = next(x for x in rows if x["delay_s"] == delay and x["scenario"] == s)
            ours = "**Yes**" if r["collided"] else "No"
            theirs = "**Yes**" if r["paper_collided"] else "No"
            line.append(f"{ours} ({theirs})")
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
                    line.append(_judged_cell(r))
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
                    line.append("n/a¹")
                    continue
                text = "error" if r["error"] else collision_cell(r["first_collision_s"])
                text += f" ({r['paper_time_s']:.2f} s)" if r["paper_time_s"] is not None else " (n/a²)"
                line.append(text)
        body.append(line)
    return md_table(["Experiment"] + [f"{s} {pt.upper()}" for s in SCENARIOS for pt in POWERTRAINS], body)


def _render_risk(rows: list[dict]) -> str:
    body = []
    for r in rows:
        label = ATTACK_LABEL[r["attack"]] if "+" in r["families"] or r["families"] in TABLE_FAMILY.values() else family(r["families"]).label
        body.append([label, r["families"], str(r["ev_class"]), r["ev_collided"], str(r["ice_class"]), r["ice_collided"], r["paper_class"]])
    return md_table(["Attack", "Runs", "EV class", "EV collided in", "ICE class", "ICE collided in", "Paper class"], body)


MARK_TEXT = {"yes": "✓", "no": "·", "no-collision": "---", "not-evaluable": "n/a¹"}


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


def _verdict_text(reproduced: bool | None) -> str:
    return {True: "reproduced", False: "not reproduced", None: "not evaluable"}[reproduced]


def _render_claims(cs: list[Claim]) -> str:
    lines = []
    for c in cs:
        line = f"- **{c.id}** — {c.text}: {_verdict(c)}{' (**fragile**)' if c.fragile else ''}. Measured: {c.measured}."
        if c.reproduced is not True and c.hinges_on:
            line += f" Hinges on: {c.hinges_on}."
        if c.reproduced is not True and c.alternative:
            line += f" Alternative reading: {c.alternative}."
        if c.fragile:
            line += f" Fragile: {c.fragile}."
        lines.append(line)
    return "\n".join(lines)


TABLE_COLUMNS = {
    "baseline": ("scenario", "powertrain", "phase", "metric", "ours", "paper", "abs_diff", "rel_diff", "agrees"),
    "dpda_collisions": ("delay_s", "scenario", "ev_first_collision_s", "ice_first_collision_s", "collided", "paper_collided"),
    "attack_performance": ("attack", "family", "scenario", "powertrain", "phase", "metric", "ours", "paper",
                           "abs_diff", "rel_diff", "agrees"),
    "metric_changes": ("id", "attack", "scenario", "powertrain", "metric", "phase", "paper_change", "ours_change",
                       "paper_direction", "ours_direction", "verdict"),
    "collision_times": ("family", "attack", "scenario", "powertrain", "first_collision_s", "collider", "victim", "paper_time_s", "error"),
    "risk_classification": ("attack", "families", "ev_class", "ev_collided", "ice_class", "ice_collided", "paper_class"),
    "ev_ice_comparison": ("attack", "column", "powertrain", "ours", "paper"),
    "claims": ("id", "kind", "text", "verdict", "measured", "hinges_on", "alternative", "fragile"),
}


def _csv(columns: Sequence[str], rows: Iterable[dict]) -> str:
    def clean(row: dict) -> dict:
        return {k: (MISSING if row.get(k) is None and k in ("ours", "paper") else ("" if row.get(k) is None else row.get(k))) for k in columns}
    return csv_text(columns, (clean(r) for r in rows))


def build_tables(results: Results) -> dict[str, list[dict]]:
    """Every table the results allow: name -> rows."""
    tables: dict[str, list[dict]] = {}
    has = results.has_family
    def run_exists(r: dict) -> bool:
        key = r.get("family", BASELINE.key)
        o = results.get(key, r["scenario"], r["powertrain"])
        return o is not None and not o.error

    if has(BASELINE.key):
        tables["baseline"] = judge.judged(baseline_rows(results), run_exists)
    if all(has(k) for k in DPDA_FAMILIES.values()):
        tables["dpda_collisions"] = dpda_collision_rows(results)
    if all(has(k) for k in TABLE_FAMILY.values()):
        tables["attack_performance"] = judge.judged(attack_performance_rows(results), run_exists)
    changes = judge.change_claims(results)
    if changes:
        tables["metric_changes"] = [
            {"id": c.id, "attack": c.attack, "scenario": c.scenario, "powertrain": c.powertrain, "metric": c.metric,
             "phase": c.phase, "paper_change": judge.clean_zero(c.paper_change, 4), "ours_change": judge.clean_zero(c.ours_change, 4),
             "paper_direction": c.paper_direction, "ours_direction": c.ours_direction or "n/a",
             "verdict": _verdict_text(c.reproduced)} for c in changes]
    tables["collision_times"] = collision_time_rows(results)
    if all(has(k) for keys in RISK_FAMILIES.values() for k in keys):
        tables["risk_classification"] = risk_rows(results)
        tables["ev_ice_comparison"] = comparison_rows(results)
    cs = claims(results)
    tables["claims"] = [{"id": c.id, "kind": "statement", "text": c.text, "verdict": _verdict(c).strip("*"), "measured": c.measured,
                         "hinges_on": c.hinges_on, "alternative": c.alternative, "fragile": c.fragile} for c in cs]
    tables["claims"] += [{"id": c.id, "kind": "metric", "text": c.text, "verdict": _verdict_text(c.reproduced),
                          "measured": c.measured, "hinges_on": "", "alternative": "", "fragile": ""} for c in changes]
    return tables


def _summary_line(results: Results, cs: Sequence[Claim], changes: Sequence, tables: dict, wall_time_s: float | None) -> list[str]:
    done = sum(c.reproduced is True for c in cs)
    mdone = sum(c.reproduced is True for c in changes)
    mnone = sum(c.reproduced is None for c in changes)
    fragile = sum(bool(c.fragile) for c in cs)
    lines = [f"{len(results.outcomes)} runs ({sum(1 for o in results.outcomes if o.error)} failed)"
             + (f", {wall_time_s:.1f} s wall" if wall_time_s is not None else "") + ".", "",
             f"- The paper's statements (collisions, orders, risk classes, baseline levels): **{done} of {len(cs)} reproduced**"
             + (f", {fragile} of them fragile (a collision within {judge.FRAGILE_S:g} s of a window edge)" if fragile else "") + "."]
    if changes:
        lines.append(f"- The paper's metric changes against its baseline (attack table, during and post phases): "
                     f"**{mdone} of {len(changes)} reproduced**" + (f" ({mnone} not evaluable)" if mnone else "") + ".")
    for name, label in (("baseline", "baseline table"), ("attack_performance", "attack table")):
        if name in tables:
            a, n = judge.agreement_counts(tables[name])
            lines.append(f"- Cells of the {label} that agree with the paper: {a} of {n}.")
    return lines + [""]


def _render_changes(changes: Sequence) -> str:
    body = [[ATTACK_LABEL[c.attack], c.scenario, c.powertrain.upper(), METRIC_LABEL[c.metric], c.phase,
             f"{judge.fmt(c.ours_change)} ({judge.fmt(c.paper_change)})",
             f"{c.ours_direction or 'n/a'} ({c.paper_direction})", _verdict_text(c.reproduced)] for c in changes]
    return md_table(["Attack", "Scenario", "Powertrain", "Metric", "Phase", "Change", "Direction", "Verdict"], body)


RULES = (
    "Each cell is `ours (paper)`. `---` is a phase that ends after the run's first collision (invalid, as in the paper). "
    f"A cell *agrees* when |ours - paper| <= max({judge.CELL_REL_TOL:.0%} of the paper's value, an absolute floor of "
    + ", ".join(f"{v:g} for {METRIC_LABEL[m]}" for m, v in judge.CELL_ABS_TOL.items())
    + "); ✗ marks a cell that does not, a phase both print as `---` agrees. "
    "n/a¹: no run or no value to compare (the run is missing or failed, or the mark cannot be evaluated); "
    "n/a²: the paper's text states no time for this run."
)


def render_markdown(results: Results, tables: dict[str, list[dict]], figures: Sequence[str] = (), wall_time_s: float | None = None,
                    beyond: str = "", out_dir: Path | None = None) -> str:
    """The report; `beyond` is the markdown of the beyond-the-paper sections (report_beyond.render_sections)."""
    cs = claims(results)
    changes = judge.change_claims(results)
    parts = ["# Reproduction of the seed paper's tables", "",
             f"Paper: {context.CITATION}", ""]
    parts += _summary_line(results, cs, changes, tables, wall_time_s)
    parts += [RULES, "",
              "The runs are in `runs/<id>/` (metrics.csv, collisions.csv, run.json, ...; with `--fcd auto`, the default, SUMO's fcd.parquet only for the runs a figure draws); every table is also a CSV beside this file.", ""]
    parts += ["## Software", "", context.render_versions(out_dir) if out_dir else "n/a¹", ""]
    parts += ["## Scenarios", "", "From the bundled scenario files (`scenarios/paper-*.toml`), as the paper's scenario table gives them.", "",
              context.render_scenarios(), ""]
    fam_rows = []
    for key in results.family_keys():
        f = family(key)
        params = ", ".join(f"{k}={v!r}" for k, v in f.params) or "none"
        fam_rows.append([f"`{key}`", f.label, f"`{f.attack}`", params, "paper" if f.paper else f"alternative: {f.reading}"])
    parts += ["## Experiments", "", "Each family runs in Scenarios I-IV with EV-ACC and ICE-ACC fleets; attack window 60-90 s.", "",
              md_table(["Family", "Label", "Attack", "Parameters", "Source"], fam_rows), ""]
    failed = [o for o in results.outcomes if o.error]
    if failed:
        parts += ["## Failed runs", ""] + [f"- {o.experiment.id}: {o.error}" for o in failed] + [""]
    if "baseline" in tables:
        parts += ["## Baseline (no attack)", "", _render_baseline(tables["baseline"]), ""]
    if "dpda_collisions" in tables:
        times = "; ".join(f"{r['delay_s']} s {r['scenario']}: EV {collision_cell(r['ev_first_collision_s'])}, ICE {collision_cell(r['ice_first_collision_s'])}"
                          for r in tables["dpda_collisions"] if r["collided"])
        parts += ["## DPDA collision status", "",
                  "`ours (paper)`; **Yes**: a collision in at least one powertrain (the paper's table does not split by powertrain). "
                  "The paper's text attributes Scenario IV's collisions to \"the adjacent positioning of attacked vehicles (vehicles 5 and 6)\"; "
                  "its scenario table, and these runs, attack 1, 5 and 6.", "",
                  _render_dpda(tables["dpda_collisions"]), "", f"Our first collisions: {times or 'none'}.", ""]
    if "attack_performance" in tables:
        incons = judge.pre_phase_inconsistencies()
        parts += ["## The six attacks (the paper's table scenario for each)", "", _render_performance(tables["attack_performance"]), ""]
        if incons:
            parts += ["The paper's own inconsistency: its attack table's pre-attack phase is the same simulation as its baseline "
                      "before the onset, yet these cells differ from its baseline table: " + "; ".join(incons)
                      + ". Our pre phases equal our baseline, so these cells cannot agree with both of the paper's tables.", ""]
    if changes:
        parts += ["## The paper's metric changes against its baseline", "",
                  "For each attack in its table scenario: the change of each metric from the baseline to the attacked run in the "
                  "during and post phases, `ours (paper)` (ours: our attacked run minus our baseline run; the paper's: its attack "
                  "table minus its baseline table). Direction `+`/`-`, or `=` when the change is within the metric's absolute floor "
                  f"above. Reproduced: the directions match and, for a change, ours is within a factor {judge.CHANGE_FACTOR:g} of the "
                  "paper's. Cells the paper prints as `---` are judged by the collision claims.", "",
                  _render_changes(changes), ""]
    parts += ["## First collision of every run", "", "`ours (paper)`; `no`: no collision in 120 s.", "",
              _render_collisions(tables["collision_times"], results.family_keys()), ""]
    repeated = judge.repeated_stated_times()
    if repeated:
        parts += ["The paper's own inconsistency: its text states the same first-collision time for different runs ("
                  + "; ".join(repeated) + "); the cells above keep it as printed.", ""]
    if "risk_classification" in tables:
        parts += ["## Risk classification", "",
                  "Per powertrain: Low = no collision in any scenario, Variable = in some, High = in all "
                  "(DPDA: a scenario counts when any of its three delays collided). Rows below the six are the alternative readings.", "",
                  _render_risk(tables["risk_classification"]), ""]
        parts += ["## EV versus ICE", "",
                  "`ours (paper)`: ✓ the better powertrain, · the other, as in the paper's risk table; --- no collision. "
                  "Speed, stability (VSD) and cohesion (THW): fleet means over the valid during and post phases of all four "
                  "scenarios (DPDA: all three delays; the pre phase when none is valid, as for BA); time to collision: the paper's table scenario; "
                  "recovery: post-phase VSD (n/a¹ when no post phase is valid).", "",
                  _render_comparison(tables["ev_ice_comparison"]), ""]
    parts += ["## The paper's claims", "",
              f"Fragile: the claim rests on a collision within {judge.FRAGILE_S:g} s of an edge of the attack window.", "",
              _render_claims(cs), ""]
    if out_dir is not None:
        fit = fit_report.render_fit_section(out_dir)  # DIR/fit.csv of `reproduce --fit`, if any
        if fit:
            parts += [fit]
    if beyond:
        parts += ["# Beyond the paper", "",
                  "Every run above also carried SUMO's SSM device on its attacked vehicles and SUMO's energy models, and "
                  "every run of the paper's families the detectors; each run of the six attacks of the paper's tables that "
                  "collided was run again with the mitigation (`mitigated/<id>/`). See docs/beyond.md.", "", beyond.strip("\n"), ""]
    if figures:
        parts += ["## Figures", "", context.render_figures(figures)]
    return "\n".join(parts)


def write_report(out_dir: Path, outcomes: Sequence[Outcome], figures: Sequence[str] = (), wall_time_s: float | None = None,
                 *, beyond_figure: Path | None = None, draw_beyond: bool = True) -> dict[str, Path]:
    """DIR/report.md and DIR/<table>.csv; returns name -> path of every file written. The beyond-the-paper
    figure is drawn here unless `draw_beyond` is False: then `beyond_figure` is the one drawn beforehand."""
    out_dir = Path(out_dir)
    results = Results(outcomes)
    tables = build_tables(results)
    written = {}
    for name, rows in tables.items():
        written[name] = write_text_atomic(out_dir / f"{name}.csv", _csv(TABLE_COLUMNS[name], rows))
    beyond = ""
    if (out_dir / "runs").is_dir():
        tables_beyond = beyond_tables.build(out_dir)
        extra = report_beyond.write_beyond_report(out_dir, tables_beyond, beyond_figure, draw=draw_beyond)
        written.update({f"beyond:{k}": v for k, v in extra.items()})
        figure = f"figures/{report_beyond.FIGURE_NAME}" if "figure" in extra else None
        beyond = report_beyond.render_sections(out_dir, tables_beyond, figure=figure, heading_level=2)
    written["report"] = write_text_atomic(out_dir / "report.md", render_markdown(results, tables, figures, wall_time_s, beyond, out_dir))
    return written
