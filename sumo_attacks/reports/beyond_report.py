"""The beyond-the-paper report: the tables of sumo_attacks/reports/beyond_tables.py as markdown, and the figure.

`write_beyond_report(DIR)` writes DIR/beyond.md, one CSV per table and
DIR/figures/detection_vs_collision.png; `render_sections(DIR)` returns the markdown for the main
report to append; `plot_detection_vs_collision` draws, per run that collided, the detectors'
latencies after the onset next to the time from onset to the first collision.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable, Sequence

from sumo_attacks.reports.beyond_tables import ATTACK_PHASE, ENERGY_TOLERANCE_PCT, _costlier, build, mitigation_attack_rows
from sumo_attacks.reports.png import save_png
from sumo_attacks.run.outputs import csv_text, write_text_atomic

FIGURE_NAME = "detection_vs_collision.png"


def plot_detection_vs_collision(rows: Sequence[dict], out_path: Path) -> Path | None:
    """One line per run that collided: a bar from the onset to the first collision, a marker per detector's latency."""
    crashed = [r for r in rows if not math.isnan(r["collision_after_onset_s"])]
    runs = list(dict.fromkeys((r["family"], r["scenario"], r["powertrain"]) for r in crashed))
    if not runs:
        return None
    import matplotlib  # heavy and only needed to draw: not imported by the tables or the runs

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    detectors = sorted({r["detector"] for r in rows})
    markers = dict(zip(detectors, ("o", "s", "^", "D", "v")))
    fig, ax = plt.subplots(figsize=(8, max(3.0, 0.28 * len(runs) + 1.2)))
    for y, key in enumerate(runs):
        mine = [r for r in crashed if (r["family"], r["scenario"], r["powertrain"]) == key]
        ax.barh(y, mine[0]["collision_after_onset_s"], color="0.85", edgecolor="0.5")
        for r in mine:
            if not math.isnan(r["latency_s"]):
                k = detectors.index(r["detector"])
                # one row per detector inside the bar, so alarms a step apart near the onset stay apart
                offset = (k - (len(detectors) - 1) / 2) * 0.25
                ax.plot(r["latency_s"], y + offset, markers[r["detector"]], color="C%d" % k, markersize=5,
                        label=r["detector"] if y == 0 else None)
    ax.set_yticks(range(len(runs)))
    ax.set_yticklabels([f"{f} {s} {p.upper()}" for f, s, p in runs], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(left=-0.5)
    ax.set_xlabel("time after the attack onset [s] (bar: first collision; markers: each detector's first alarm)")
    handles = [plt.Line2D([], [], marker=markers[d], linestyle="", color="C%d" % i, label=d) for i, d in enumerate(detectors)]
    ax.legend(handles=handles, loc="lower right", fontsize=8)
    ax.set_title("Detection time vs time to collision")
    fig.tight_layout()
    return save_png(fig, Path(out_path), dpi=120)  # atomically: a figure cut short is never seen


# --------------------------------------------------------------------------- rendering


def _cell(x, digits: int = 2) -> str:
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if math.isnan(x):
            return "---"
        text = f"{x:.{digits}f}"
        return text[1:] if text.startswith("-") and float(text) == 0 else text  # no '-0.00'
    return str(x)


def _md(columns: Sequence[str], rows: Iterable[dict], digits: int = 2) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(r[c], digits) for c in columns) + " |" for r in rows]
    return "\n".join(lines)


def render_sections(folder: Path, tables: dict[str, list[dict]] | None = None, figure: str | None = None,
                    heading_level: int = 2) -> str:
    """The markdown of the beyond-the-paper sections (headings at `heading_level`)."""
    t = tables or build(folder)
    h = "#" * heading_level
    parts = [f"{h} Shorter time to collision, from SUMO's SSM device", "",
             "The paper's \"shorter time to collision\" column of its EV-vs-ICE table marks the powertrain that collides first, "
             "and can mark only the attacks that collide (`---`). SUMO's SSM device on the attacked vehicles gives the minimum "
             f"time to collision (TTC) of each attacked vehicle behind its leader and of its follower behind it during the attack "
             f"({ATTACK_PHASE} phase; 0 s = a collision), so every attack gets an answer. Per scenario the powertrain closer to a "
             "collision is the one that collides earlier, else the one with the smaller minimum TTC; `ssm_shorter_ttc` is the "
             "powertrain that is closer in more of the four scenarios (`tie` when equally many), and `agrees` compares it with the "
             "paper's mark (blank where the paper has none). TTC columns: the lowest over the scenarios.", "",
             _md(("attack", "family", "paper_shorter_ttc", "ssm_shorter_ttc", "agrees", "ev_min_ttc_s", "ice_min_ttc_s",
                  "scenarios_ev_shorter", "scenarios_ice_shorter"), t.get("beyond_ssm_paper", [])), ""]
    others = [r for r in t["beyond_ssm_attacks"] if r["family"] not in {x["family"] for x in t.get("beyond_ssm_paper", [])}]
    if others:
        parts += ["The other families (DPDA's other delays, the alternative readings; the V2X attacks with `sumo-attacks beyond`):", "",
                  _md(("family", "ev_min_ttc_s", "ice_min_ttc_s", "shorter_ttc", "scenarios_ev_shorter", "scenarios_ice_shorter"), others), ""]
    parts += ["Per scenario (with the maximum DRAC, m/s^2): beyond_ssm.csv.", "",
              f"{h} Energy cost of each attack, EV vs ICE (SUMO's electric model and HBEFA4 petrol)", "",
              "ACC vehicles over the attack and the recovery after it (during + post phases): the change of the energy per 100 km "
              "(EV kWh/100 km, ICE l/100 km) against the same scenario's baseline, averaged over the scenarios in which the run "
              "did not collide before it ended (a collided run has no valid energy; `*_valid_scenarios` counts the rest, `---` none). "
              f"`costlier`: the powertrain the attack costs relatively more (`tie` within {ENERGY_TOLERANCE_PCT:g} percentage points, "
              f"`neither` when both change by less than +{ENERGY_TOLERANCE_PCT:g} %). Why an EV's change can be negative while an ICE's is "
              "positive: in SUMO's models an EV recuperates when it brakes and needs less energy per km at lower speed, while a petrol "
              "car's fuel per km rises at low speed and idling; part of the re-acceleration after an attack also falls after the 120 s run. "
              "Per scenario, also per vehicle: beyond_energy.csv.", "",
              _md(("family", "ev_change_pct", "ev_valid_scenarios", "ice_change_pct", "ice_valid_scenarios", "costlier"),
                  [{**r, "costlier": _costlier(r)} for r in t["beyond_energy_attacks"]], 1), "",
              f"{h} Detection", "",
              "Per attack and detector over its scenarios and powertrains (definitions: docs/beyond.md). `detected`: attacked "
              "vehicle-runs detected inside their window, of those whose data the attack moved beyond the sensor noise; "
              "`not_detectable`: the others (left out of the TPR). TPR and FPR per vehicle (pooled counts) and per run (mean "
              "of the runs' rates); the baseline rows' FPR is on clean runs, the attacks' on the clean vehicles of attacked runs. "
              "`pre_onset`: targets alarmed before the onset. Latency after the onset over the detected vehicles (median, max) "
              "and of each run's first detection (median); `collider_warned`: runs whose colliding vehicle was alarmed before "
              "it collided, of `collided_runs` (median warning). Per run: beyond_detection.csv.", "",
              _md(("family", "detector", "runs", "detected", "not_detectable", "tpr_per_vehicle", "tpr_per_run", "false_positives",
                   "fpr_per_vehicle", "fpr_per_run", "pre_onset_alarms", "median_latency_s", "max_latency_s", "median_first_latency_s",
                   "collided_runs", "detected_before_collision", "collider_warned", "median_warning_s"),
                  t["beyond_detection_attacks"]), ""]
    if figure:
        parts += ["Detection time vs time to collision (every run that collided: the bar ends at the first collision, "
                  "the markers are the detectors' first alarms, both after the attack onset):", "",
                  f"![detection vs collision]({figure})", ""]
    rows = t["beyond_mitigation"]
    parts += [f"{h} Mitigation (sensor-only IDM fallback on the consistency detector's alarm)", "",
              "Collisions without and with mitigation, and the attack-window V_avg with mitigation against the baseline "
              "(cost in %, > 0: slower than the baseline; `---`: the phase is invalid because of a collision).", ""]
    if rows:
        avoided = sum(r["avoided"] for r in rows)
        collided = sum(r["collisions_off"] > 0 for r in rows)
        parts += [f"Mitigation avoided the collisions of {avoided} of the {collided} runs that collided without it.", "",
                  _md(("family", "scenario", "powertrain", "collisions_off", "first_collision_off_s", "collisions_on", "first_collision_on_s",
                       "avoided", "v_avg_baseline_mps", "v_avg_on_mps", "v_avg_cost_pct"), rows), ""]
        summary = mitigation_attack_rows(rows)
        parts += ["Per attack, EV vs ICE:", "",
                  _md(("family", "powertrain", "runs", "collided_off", "avoided", "mean_v_avg_cost_pct"), summary, 1), ""]
    else:
        parts += ["No mitigated runs.", ""]
    return "\n".join(parts)


def draw_figure(folder: Path, tables: dict[str, list[dict]] | None = None) -> Path | None:
    """DIR/figures/detection_vs_collision.png from the runs' detection summaries (None: no run collided)."""
    folder = Path(folder)
    tables = build(folder) if tables is None else tables
    return plot_detection_vs_collision(tables["beyond_detection"], folder / "figures" / FIGURE_NAME)


def write_beyond_report(folder: Path, tables: dict[str, list[dict]] | None = None, figure: Path | None = None, *,
                        draw: bool = True) -> dict[str, Path]:
    """DIR/beyond.md, DIR/<table>.csv and DIR/figures/detection_vs_collision.png.

    `tables`: build(DIR), when already built. `draw=False`: the figure was drawn beforehand (`draw_figure`,
    `reproduce` does so in a worker while the last runs finish) and `figure` is its path (None: none)."""
    folder = Path(folder)
    tables = build(folder) if tables is None else tables
    written: dict[str, Path] = {}
    for name, rows in tables.items():
        if rows:
            columns = tuple(c for c in rows[0] if not c.startswith("_"))  # "_" keys: the raw rows behind a table
            written[name] = write_text_atomic(folder / f"{name}.csv", csv_text(columns, rows))
    fig = draw_figure(folder, tables) if draw else figure
    if fig:
        written["figure"] = Path(fig)
    text = "# Beyond the paper: SSM, energy, detection, mitigation\n\n" + render_sections(folder, tables, f"figures/{FIGURE_NAME}" if fig else None)
    written["report"] = write_text_atomic(folder / "beyond.md", text)
    return written
