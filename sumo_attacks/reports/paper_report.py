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
from sumo_attacks.reports.paper_claims import Claim, claims
from sumo_attacks.reports.paper_tables import (
    ATTACK_LABEL, ATTACK_ORDER, DPDA_FAMILIES, METRIC_LABEL, METRICS, MISSING, PHASES, RISK_FAMILIES, Outcome, Results,
    attack_performance_rows, baseline_rows, cell, collision_cell, collision_time_rows, comparison_rows, dpda_collision_rows,
    md_table, risk_rows,
)
from sumo_attacks.run.outputs import csv_text, write_text_atomic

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
        "The runs are in `runs/<id>/` (metrics.csv, collisions.csv, run.json; fcd.csv.gz for the runs a figure draws); every table is also a CSV beside this file.",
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
        extra = report_beyond.write_beyond_report(out_dir)
        written.update({f"beyond:{k}": v for k, v in extra.items()})
        figure = f"figures/{report_beyond.FIGURE_NAME}" if "figure" in extra else None
        beyond = report_beyond.render_sections(out_dir, figure=figure, heading_level=2)
    written["report"] = write_text_atomic(out_dir / "report.md", render_markdown(results, tables, figures, wall_time_s, beyond))
    return written
