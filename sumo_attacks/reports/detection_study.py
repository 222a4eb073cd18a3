"""The tables, markdown and figure of the detection study (sumo_attacks/campaigns/study_detection.py).

From the finished runs: per (network, attack family) the three detectors scored on the pooled
message logs of its runs by `score_logs` (the same code as `sumo-attacks detect`), their F1 set
beside VeReMi NextGen's published CaTCH F1 for the closest attack type (`PUBLISHED_F1`), and
the runs counted per severity class (sumo_attacks/core/severity.py). Every file is written
atomically.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from sumo_attacks.core.attacker_types import GENUINE
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.severity import CLASSES
from sumo_attacks.reports.png import save_png

#: VeReMi NextGen's CaTCH F1 (low, high; None: not given) for the attack type closest to ours, as
#: quoted in issue 16 (our attack name -> (their attack type, low, high))
PUBLISHED_F1 = {
    "dpda": ("time delay", 0.02, 0.13),
    "fa": ("sudden constant speed", 0.28, 0.42),
    "pa": ("congestion Sybil", 0.14, 0.37),
    "offset": ("position offset", None, 0.96),
}
DETECTORS = ("consistency", "residual", "plausibility")
F1_FILE, SEVERITY_FILE, RUNS_FILE, STUDY_FILE, FIGURE_FILE = "f1.csv", "severity.csv", "runs.csv", "study.md", "detection_study.png"
F1_COLUMNS = ("network", "family", "attack", "control", "attacker_type", "detector", "runs", "positives", "negatives", "tp", "fp", "fn",
              "precision", "recall", "f1", "weighted_f1", "veremi_closest", "veremi_f1_low", "veremi_f1_high")
SEVERITY_COLUMNS = ("network", "family", "attack", "runs", *CLASSES, "failed", "peak_decel_median_mps2", "peak_decel_max_mps2")
RUNS_COLUMNS = ("id", "network", "family", "attack", "scenario", "powertrain", "seed", "severity", "error", "run_dir")
#: suffix of the network of the rows whose negatives are a control family's messages
WITH_CONTROL = "+control"


@dataclass(frozen=True)
class StudyRun:
    id: str
    network: str  # "ring" | "grid"
    family: str  # catalog family key ("dpda-6s")
    attack: str  # registered attack name ("dpda")
    label: str
    run_dir: str
    scenario: str = ""
    powertrain: str = ""
    seed: int | None = None
    error: str | None = None
    compare: bool = True  # set beside the published F1 (False: a control run)

    def with_error(self, error: str | None) -> "StudyRun":
        return dataclasses.replace(self, error=error)

    def severity(self) -> str:
        """The run's severity class, from its severity.csv ("" when the run failed)."""
        return self._severity_row().get("severity", "")

    def peak_decel_mps2(self) -> float:
        """The run's peak deceleration (any vehicle, from the attack's onset), from its severity.csv."""
        return float(self._severity_row().get("peak_decel_mps2", "nan"))

    def _severity_row(self) -> dict:
        if self.error:
            return {}
        with open(Path(self.run_dir) / "severity.csv", encoding="utf-8", newline="") as f:
            return next(csv.DictReader(f))


def groups(runs: Sequence[StudyRun]) -> dict[tuple[str, str], list[StudyRun]]:
    """The runs per (network, family), in the order of the runs."""
    out: dict[tuple[str, str], list[StudyRun]] = {}
    for r in runs:
        out.setdefault((r.network, r.family), []).append(r)
    return out


def scores_path(out_dir: Path, network: str, family: str) -> Path:
    return Path(out_dir) / "scores" / f"{network}_{family}" / "scores.csv"


def score_job(job: tuple) -> tuple[tuple[str, object], tuple[str, object] | None]:
    """One group's scoring, in any process. job = (the group's run dirs, its network's control run
    dirs or None). Each log is read once. First the pooled logs, as `sumo-attacks detect` scores
    them; then, with controls, the same logs pooled with the control's, the control's records
    relabelled genuine (the same takeover, not falsified). Each result is ("ok", score rows) or
    ("error", why it could not be scored); the second is None without controls."""
    from sumo_attacks.run.message_log import gc_paused, read_log, score_messages  # lazy: loads numpy

    dirs, controls = job
    with gc_paused():
        try:
            logs = [read_log(Path(d)) for d in dirs]
        except ConfigError as exc:
            return ("error", str(exc)), None if controls is None else ("error", str(exc))
        pooled = logs[0] if len(logs) == 1 else _prefixed(logs, "{}:")
        alone = (("ok", score_messages(pooled)) if pooled else
                 ("error", str(ConfigError(str(dirs[0]), "LOGS", "holds no type 3 record"))))  # as score_logs says it
        if controls is None:
            return alone, None
        try:
            control = [dataclasses.replace(m, code=GENUINE) for m in _prefixed([read_log(Path(d)) for d in controls], "c{}:")]
        except ConfigError as exc:
            return alone, ("error", str(exc))
        return alone, ("ok", score_messages(_prefixed(logs, "a{}:") + control))


def _prefixed(logs: Sequence[list], pattern: str) -> list:
    """The messages of several logs pooled, log i's streams named pattern.format(i) + stream (as
    read_log's prefix names them), so that no two logs share a stream."""
    return [dataclasses.replace(m, stream=pattern.format(i) + m.stream) for i, log in enumerate(logs) for m in log]


def _f1_row(network: str, family: str, ok: Sequence[StudyRun], s: dict, runs: int, control: bool) -> dict:
    ref = PUBLISHED_F1.get(ok[0].attack) if ok[0].compare else None
    return {"network": network, "family": family, "attack": ok[0].attack, "control": control,
            "attacker_type": s["attacker_type"], "detector": s["detector"], "runs": runs,
            **{k: s[k] for k in ("positives", "negatives", "tp", "fp", "fn", "precision", "recall", "f1", "weighted_f1")},
            "veremi_closest": ref[0] if ref else "",
            "veremi_f1_low": ref[1] if ref and ref[1] is not None else math.nan,
            "veremi_f1_high": ref[2] if ref else math.nan}


def f1_rows(out_dir: Path, runs: Sequence[StudyRun], map_fn=map) -> tuple[list[dict], list[str]]:
    """(rows of f1.csv, notes on groups that could not be scored); writes each group's scores.csv.
    `map_fn` maps score_job over the groups (a process pool's map scores them in parallel; the
    rows come out in the same order either way): first every group alone, then, network by
    network, each compared family pooled with its network's control."""
    from sumo_attacks.run.message_log import SCORE_COLUMNS
    from sumo_attacks.run.outputs import csv_text, write_text_atomic

    notes: list[str] = []
    by_group = {key: [r for r in group if not r.error] for key, group in groups(runs).items()}  # the runs that finished
    for (network, family), ok in by_group.items():
        if not ok:
            notes.append(f"{network} {family}: every run failed")
    controls = {network: [r for (n, _), ok in by_group.items() if n == network for r in ok if not r.compare]
                for network in dict.fromkeys(r.network for r in runs)}
    scored = [(network, family, ok, controls[network] if controls[network] and ok[0].compare else None)
              for (network, family), ok in by_group.items() if ok]
    jobs = [([r.run_dir for r in ok], None if pool is None else [r.run_dir for r in pool]) for _, _, ok, pool in scored]
    results = list(map_fn(score_job, jobs))
    pooled_order = [(k, None) for k in range(len(scored))]
    control_order = [(k, "control") for network in controls for k, (n, _, _, pool) in enumerate(scored)
                     if n == network and pool is not None]
    rows = []
    for k, which in pooled_order + control_order:
        network, family, ok, pool = scored[k]
        status, result = results[k][0] if which is None else results[k][1]
        name = network if which is None else network + WITH_CONTROL
        if status == "error":
            notes.append(f"{name} {family}: not scored ({result})")
            continue
        write_text_atomic(scores_path(out_dir, name, family), csv_text(SCORE_COLUMNS, result))
        for s in result:
            if s["attacker_type"] == GENUINE:
                if which is None:
                    notes.append(f"{network} {family} {s['detector']}: no attacked message in its logs")
                continue
            if which is None:
                rows.append(_f1_row(network, family, ok, s, len(ok), not ok[0].compare))
            else:
                rows.append(_f1_row(name, family, ok, s, len(ok) + len(pool), False))
    return rows, notes


def severity_rows(runs: Sequence[StudyRun]) -> list[dict]:
    """Per (network, family): the runs counted per severity class (failed runs apart)."""
    out = []
    for (network, family), group in groups(runs).items():
        counts = {c: 0 for c in CLASSES}
        for r in group:
            if not r.error:
                counts[r.severity()] += 1
        peaks = [r.peak_decel_mps2() for r in group if not r.error]
        out.append({"network": network, "family": family, "attack": group[0].attack,
                    "runs": sum(counts.values()), **counts, "failed": sum(1 for r in group if r.error),
                    "peak_decel_median_mps2": statistics.median(peaks) if peaks else math.nan,
                    "peak_decel_max_mps2": max(peaks) if peaks else math.nan})
    return out


def f1_of_counts(row: dict) -> float:
    """2 TP / (2 TP + FP + FN): scores.csv's F1 where that is defined, and 0 where the detector
    flagged no positive (precision undefined there, recall 0)."""
    tp, fp, fn = int(row["tp"]), int(row["fp"]), int(row["fn"])
    return 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else math.nan


def _f(x: float, digits: int = 2) -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _published(row: dict) -> str:
    if not row.get("veremi_closest"):
        return "-"
    low, high = row["veremi_f1_low"], row["veremi_f1_high"]
    span = f"up to {high:.2f}" if isinstance(low, float) and math.isnan(low) else f"{low:.2f}-{high:.2f}"
    return f"{row['veremi_closest']}: {span}"


def markdown(runs: Sequence[StudyRun], f1: Sequence[dict], severity: Sequence[dict], notes: Sequence[str], command: str,
             wall_s: float, grid: dict | None, scoring_s: float = 0.0) -> str:
    labels = {(r.network, r.family): r.label for r in runs}
    by = {(r["network"], r["family"], r["detector"]): r for r in f1}
    present = {r["network"] for r in f1}
    # the grid's own logs hold no genuine record (precision 1 by construction): its F1 is the one
    # with the control's records as negatives, when there is a control
    networks = [n for n in ("ring", "grid" + WITH_CONTROL) if n in present] + (
        ["grid"] if "grid" in present and "grid" + WITH_CONTROL not in present else [])
    families = list(dict.fromkeys(r.family for r in runs if r.compare))
    failed = [r for r in runs if r.error]
    lines = [
        "# Detection study: F1 per attack type and severity per run (issue 16)", "",
        f"Command: `{command}`; {len(runs)} runs ({len(failed)} failed), {wall_s:.0f} s wall for the runs and "
        f"{scoring_s:.0f} s for the scoring and tables.", "",
        "Ring: the paper's Scenarios I-IV as chosen, each powertrain; message logs at 10 Hz in the VeReMi layout (`--messages veremi-gz`; `veremi` with `--logs keep`).",
    ]
    if grid:
        lines.append(f"Grid: netgenerate {grid['grid']}x{grid['grid']} traffic-light grid ({grid['block_m']:g} m blocks, one lane), "
                     f"randomTrips every {grid['period_s']:g} s (seed {grid['net_seed']}), {grid['end_s']:g} s at "
                     f"{grid['step_s']:g} s steps, {grid['target_fraction']:g} of the vehicles attacked in {grid['window']} s, "
                     "SUMO's own car-following model of each vehicle, one run per seed.")
    lines += ["", "## F1 per attack type (message level, pooled over the runs of each row)", "",
              "F1 = 2 TP / (2 TP + FP + FN) over the type 3 records (0 where a detector flagged no positive; "
              "scores.csv leaves it empty there); a positive is a record the attack manipulated. "
              "VeReMi NextGen: the published CaTCH F1 of the closest attack type (as quoted in issue 16).", ""]
    head = "| attack | VeReMi NextGen CaTCH F1 |"
    rule = "|---|---|"
    for n in networks:
        for d in DETECTORS:
            head += f" {n} {d} |"
            rule += "---|"
    lines += [head, rule]
    for fam in families:
        cells = []
        ref = "-"
        for n in networks:
            for d in DETECTORS:
                row = by.get((n, fam, d))
                cells.append(_f(f1_of_counts(row)) if row else "")
                if row and row.get("veremi_closest"):
                    ref = _published(row)
        if not any(cells):
            continue
        label = labels.get((networks[0].split("+")[0], fam), fam)
        lines.append(f"| {label} | {ref} | " + " | ".join(cells) + " |")
    controls = [r for r in runs if not r.compare]
    for network in dict.fromkeys(r.network for r in controls):
        shares = [(d, by.get((network, controls[0].family, d))) for d in DETECTORS]
        lines += ["", f"{network}: share of the control's records (the truth, same takeover) each detector flags "
                  f"(its false-alarm rate there): " + ", ".join(f"{d} {_f(r['recall'], 3)}" for d, r in shares if r) + "."]
    lines += ["", "Precision / recall and the counts behind each F1 (`f1.csv`; per group `scores/<network>_<family>/scores.csv`):", "",
              "| network | attack | detector | runs | positives | negatives | TP | FP | FN | precision | recall | F1 | weighted F1 |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in f1:
        lines.append(f"| {r['network']} | {r['family']} | {r['detector']} | {r['runs']} | {r['positives']} | {r['negatives']} | "
                     f"{r['tp']} | {r['fp']} | {r['fn']} | {_f(r['precision'], 3)} | {_f(r['recall'], 3)} | {_f(r['f1'], 3)} | "
                     f"{_f(r['weighted_f1'], 3)} |")
    lines += ["", "## Severity classes (runs per class)", "",
              "Classes as ComFASE and SUFI use them (non-effective: no deviation from the attack-free run; negligible: peak "
              "deceleration up to 1.5 m/s^2; benign: up to 5 m/s^2; severe braking: above; collision). ComFASE's published "
              "class shares: not available to this study (not found), so only ours are given.", "",
              "| network | attack | runs | " + " | ".join(CLASSES) + " | failed | peak decel. median / max (m/s^2) |",
              "|---|---|---|" + "---|" * len(CLASSES) + "---|---|"]
    for r in severity:
        lines.append(f"| {r['network']} | {labels.get((r['network'], r['family']), r['family'])} | {r['runs']} | "
                     + " | ".join(str(r[c]) for c in CLASSES)
                     + f" | {r['failed']} | {_f(r['peak_decel_median_mps2'], 1)} / {_f(r['peak_decel_max_mps2'], 1)} |")
    if notes or failed:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes] + [f"- failed: {r.id}: {r.error}" for r in failed]
    lines += ["", f"Figure: `{FIGURE_FILE}`.", ""]
    return "\n".join(lines)


def figure(out_dir: Path, f1: Sequence[dict], severity: Sequence[dict]) -> Path | None:
    """F1 per attack and detector beside the published range (left), severity classes per attack (right)."""
    if not f1 and not severity:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 4.8))
    # no negatives: no precision; a control's "positives" are the truth
    keys = list(dict.fromkeys((r["network"], r["family"]) for r in f1 if int(r["negatives"]) > 0 and not r["control"]))
    width = 0.8 / len(DETECTORS)
    colors = {"consistency": "#1f77b4", "residual": "#ff7f0e", "plausibility": "#2ca02c"}
    by = {(r["network"], r["family"], r["detector"]): r for r in f1}
    for i, (n, fam) in enumerate(keys):
        for j, d in enumerate(DETECTORS):
            row = by.get((n, fam, d))
            if row and not math.isnan(row["f1"]):
                ax1.bar(i - 0.4 + (j + 0.5) * width, row["f1"], width, color=colors[d], label=d if i == 0 else None)
        ref = next((by[(n, fam, d)] for d in DETECTORS if (n, fam, d) in by), None)
        if ref and ref["veremi_closest"]:
            low = 0.0 if math.isnan(ref["veremi_f1_low"]) else ref["veremi_f1_low"]
            ax1.fill_between([i - 0.45, i + 0.45], low, ref["veremi_f1_high"], color="grey", alpha=0.3,
                             label="VeReMi NextGen CaTCH (closest type)" if not any(
                                 t.get_label().startswith("VeReMi") for t in ax1.collections) else None)
    ax1.set_xticks(range(len(keys)), [f"{n}\n{fam}" for n, fam in keys], fontsize=7, rotation=45)
    ax1.set_ylim(0, 1.3)
    ax1.set_ylabel("F1 (message level)")
    ax1.legend(fontsize=7, loc="upper center", ncol=2)
    ax1.set_title("Detectors' F1 per attack")
    shades = ("#c7e9c0", "#fdd0a2", "#fdae6b", "#e6550d", "#a50f15")
    bottom = [0] * len(severity)
    for c, shade in zip(CLASSES, shades):
        vals = [r[c] for r in severity]
        ax2.bar(range(len(severity)), vals, bottom=bottom, color=shade, label=c)
        bottom = [b + v for b, v in zip(bottom, vals)]
    ax2.set_xticks(range(len(severity)), [f"{r['network']}\n{r['family']}" for r in severity], fontsize=7, rotation=45)
    ax2.set_ylabel("runs")
    ax2.set_ylim(0, max(bottom, default=1) * 1.3)
    ax2.set_title("Severity class per run (ComFASE/SUFI classes)")
    ax2.legend(fontsize=7, loc="upper center", ncol=3)
    fig.tight_layout()
    return save_png(fig, Path(out_dir) / FIGURE_FILE)


def write_study(out_dir: Path, runs: Sequence[StudyRun], command: str, wall_s: float, grid: dict | None = None,
                map_fn=map) -> dict[str, Path]:
    """Every output of the study from its finished runs (`map_fn`: see f1_rows)."""
    from sumo_attacks.run.outputs import csv_text, write_text_atomic  # lazy: loads lxml

    out_dir = Path(out_dir)
    started = time.perf_counter()
    f1, notes = f1_rows(out_dir, runs, map_fn)
    sev = severity_rows(runs)
    run_rows = [{"id": r.id, "network": r.network, "family": r.family, "attack": r.attack, "scenario": r.scenario,
                 "powertrain": r.powertrain, "seed": "" if r.seed is None else r.seed, "severity": r.severity(),
                 "error": r.error or "", "run_dir": r.run_dir} for r in runs]
    written = {
        "f1": write_text_atomic(out_dir / F1_FILE, csv_text(F1_COLUMNS, f1)),
        "severity": write_text_atomic(out_dir / SEVERITY_FILE, csv_text(SEVERITY_COLUMNS, sev)),
        "runs": write_text_atomic(out_dir / RUNS_FILE, csv_text(RUNS_COLUMNS, run_rows)),
    }
    path = figure(out_dir, f1, sev)
    if path is not None:
        written["figure"] = path
    written["study"] = write_text_atomic(out_dir / STUDY_FILE, markdown(runs, f1, sev, notes, command, wall_s, grid,
                                                                            time.perf_counter() - started))
    return written
