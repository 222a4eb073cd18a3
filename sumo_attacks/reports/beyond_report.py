"""The beyond-the-paper sections of the reproduction report, from run folders.

Given DIR with runs/<id>/ (devices + detection) and mitigated/<id>/ (see
sumo_attacks/campaigns/beyond.py), these functions build the tables and the figure:

- `ssm_rows`: the paper's "shorter time to collision" column from SUMO's SSM device: per attack
  and scenario, the minimum TTC of the attacked vehicles and their followers in the attack
  window, EV vs ICE, and which powertrain comes closer to a collision;
- `energy_rows`: the energy cost of each attack, EV (kWh/100 km) vs ICE (l/100 km), of the ACC
  vehicles in the attack window, relative to the same scenario's baseline;
- `detection_rows` and `plot_detection_vs_collision`: per attack and detector, the detection
  latency after the onset next to the time from onset to the first collision, with the true
  and false positive rates (the baseline runs give the false-positive rate);
- `mitigation_rows`: collisions with and without mitigation and the cost in V_avg.

`write_beyond_report(DIR)` writes DIR/beyond.md, one CSV per table and DIR/figures/detection_vs_collision.png;
`render_sections(DIR)` returns the markdown for the main report to append.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

from sumo_attacks.run.outputs import csv_text, write_text_atomic

ATTACK_PHASE = "during"
FIGURE_NAME = "detection_vs_collision.png"


def _read_csv(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _num(text: str | None) -> float:
    try:
        return float(text) if text not in (None, "") else math.nan
    except ValueError:
        return math.nan


@dataclass
class Run:
    id: str
    family: str
    scenario: str
    powertrain: str
    metrics: dict[str, dict] = field(default_factory=dict)
    detection: dict[str, dict] = field(default_factory=dict)
    detection_vehicles: list[dict] = field(default_factory=list)  # detection.csv rows
    energy: list[dict] = field(default_factory=list)
    first_collision_s: float | None = None
    collisions: int = 0

    def metric(self, phase: str, column: str) -> float:
        return _num(self.metrics.get(phase, {}).get(column))

    def valid(self, phase: str) -> bool:
        return self.metrics.get(phase, {}).get("valid") == "true"


def read_runs(folder: Path) -> dict[str, Run]:
    """Every finished run (with run.json) under folder, by id `<family>_<scenario>_<powertrain>`."""
    out: dict[str, Run] = {}
    folder = Path(folder)
    if not folder.is_dir():
        return out
    for run_dir in sorted(p for p in folder.iterdir() if (p / "run.json").is_file()):
        parts = run_dir.name.rsplit("_", 2)
        if len(parts) != 3:
            continue
        run = Run(run_dir.name, *parts)
        run.metrics = {r["phase"]: r for r in _read_csv(run_dir / "metrics.csv")}
        run.detection = {r["detector"]: r for r in _read_csv(run_dir / "detection_summary.csv")}
        run.detection_vehicles = _read_csv(run_dir / "detection.csv")
        run.energy = _read_csv(run_dir / "energy.csv")
        collisions = _read_csv(run_dir / "collisions.csv")
        run.collisions = len(collisions)
        run.first_collision_s = min((_num(c["time_s"]) for c in collisions), default=None)
        out[run.id] = run
    return out


def _families(runs: dict[str, Run]) -> list[str]:
    seen: list[str] = []
    for r in runs.values():
        if r.family not in seen:
            seen.append(r.family)
    from sumo_attacks.campaigns.beyond import beyond_families

    order = {f.key: i for i, f in enumerate(beyond_families())}
    return sorted(seen, key=lambda k: (order.get(k, len(order)), k))


def _get(runs, family, scenario, pt) -> Run | None:
    return runs.get(f"{family}_{scenario}_{pt}")


def _scenarios(runs) -> list[str]:
    return sorted({r.scenario for r in runs.values()}, key=lambda s: ("I", "II", "III", "IV").index(s) if s in ("I", "II", "III", "IV") else 9)


# --------------------------------------------------------------------------- SSM


def ssm_rows(runs: dict[str, Run]) -> list[dict]:
    """Per attack family and scenario: min TTC in the attack window, EV vs ICE."""
    rows = []
    for fam in _families(runs):
        if fam == "baseline":
            continue
        for s in _scenarios(runs):
            ev, ice = _get(runs, fam, s, "ev"), _get(runs, fam, s, "ice")
            if ev is None and ice is None:
                continue
            te = ev.metric(ATTACK_PHASE, "min_ttc_s") if ev else math.nan
            ti = ice.metric(ATTACK_PHASE, "min_ttc_s") if ice else math.nan
            ce = ev.first_collision_s if ev and ev.first_collision_s is not None else math.inf
            ci = ice.first_collision_s if ice and ice.first_collision_s is not None else math.inf
            # closer to a collision: the earlier collision, else the smaller minimum TTC
            if math.isnan(te) or math.isnan(ti):
                shorter = ""
            elif (ce, te) < (ci, ti):
                shorter = "ev"
            elif (ci, ti) < (ce, te):
                shorter = "ice"
            else:
                shorter = "tie"
            rows.append({"family": fam, "scenario": s, "ev_min_ttc_s": te, "ice_min_ttc_s": ti,
                         "ev_first_collision_s": ce if math.isfinite(ce) else math.nan,
                         "ice_first_collision_s": ci if math.isfinite(ci) else math.nan,
                         "ev_max_drac_mps2": ev.metric(ATTACK_PHASE, "max_drac_mps2") if ev else math.nan,
                         "ice_max_drac_mps2": ice.metric(ATTACK_PHASE, "max_drac_mps2") if ice else math.nan,
                         "shorter_ttc": shorter})
    return rows


def ssm_attack_rows(rows: Sequence[dict]) -> list[dict]:
    """Per attack: the lowest min TTC over the scenarios, EV vs ICE (the paper's column)."""
    out = []
    for fam in dict.fromkeys(r["family"] for r in rows):
        mine = [r for r in rows if r["family"] == fam]
        te = min((r["ev_min_ttc_s"] for r in mine if not math.isnan(r["ev_min_ttc_s"])), default=math.nan)
        ti = min((r["ice_min_ttc_s"] for r in mine if not math.isnan(r["ice_min_ttc_s"])), default=math.nan)
        ev_wins = sum(r["shorter_ttc"] == "ev" for r in mine)
        ice_wins = sum(r["shorter_ttc"] == "ice" for r in mine)
        shorter = "ev" if ev_wins > ice_wins else "ice" if ice_wins > ev_wins else ("tie" if mine else "")
        out.append({"family": fam, "ev_min_ttc_s": te, "ice_min_ttc_s": ti, "shorter_ttc": shorter,
                    "scenarios_ev_shorter": ev_wins, "scenarios_ice_shorter": ice_wins})
    return out


def paper_mark(attack: str) -> str:
    """The paper's "shorter time to collision" mark of an attack: "ev", "ice", "---" (no collision) or ""."""
    from sumo_attacks.core import paper_data as paper

    row = paper.risk_classification().get(attack)
    if row is None:
        return ""
    ev, ice = row.marks[("shorter_time_to_collision", "ev")], row.marks[("shorter_time_to_collision", "ice")]
    if ev == "yes" and ice != "yes":
        return "ev"
    if ice == "yes" and ev != "yes":
        return "ice"
    return "---" if "no-collision" in (ev, ice) else ""


def ssm_paper_rows(attack_rows: Sequence[dict]) -> list[dict]:
    """The paper's "shorter time to collision" column next to ours from the SSM device, for the
    six attacks (the family of each the paper's tables use). The paper can only mark attacks
    that collided ('---' otherwise); the SSM minimum TTC gives an answer for every attack."""
    from sumo_attacks.campaigns.experiments import TABLE_FAMILY

    by_family = {r["family"]: r for r in attack_rows}
    out = []
    for attack, fam in TABLE_FAMILY.items():
        r = by_family.get(fam)
        if r is None:
            continue
        theirs = paper_mark(attack)
        ours = r["shorter_ttc"]
        agrees = "" if theirs in ("", "---") or ours == "" else ("yes" if ours == theirs else "no")
        out.append({"attack": attack, "family": fam, "paper_shorter_ttc": theirs, "ssm_shorter_ttc": ours,
                    "ev_min_ttc_s": r["ev_min_ttc_s"], "ice_min_ttc_s": r["ice_min_ttc_s"],
                    "scenarios_ev_shorter": r["scenarios_ev_shorter"], "scenarios_ice_shorter": r["scenarios_ice_shorter"],
                    "agrees": agrees})
    return out


# --------------------------------------------------------------------------- energy


ENERGY_PHASES = ("during", "post")  # the attack and the recovery after it


def _acc_energy(run: Run, electric: bool) -> tuple[float, float, int]:
    """(energy in kWh or l, distance in km, vehicles) of the ACC vehicles over ENERGY_PHASES."""
    energy = km = 0.0
    vehicles = set()
    for r in run.energy:
        if r["phase"] not in ENERGY_PHASES or r["vehicle_type"] == "HDV":
            continue
        energy += _num(r["electricity_kwh"] if electric else r["fuel_l"])
        km += _num(r["distance_m"]) / 1000.0
        vehicles.add(r["vehicle_id"])
    return energy, km, len(vehicles)


def energy_rows(runs: dict[str, Run]) -> list[dict]:
    """Per attack, scenario and powertrain: the ACC vehicles' energy over the attack and the
    recovery after it (during + post), per 100 km and per vehicle, against the same scenario's
    baseline. Per distance alone misleads when an attack nearly stops traffic: the kinetic
    energy recuperated over a few metres makes an EV's kWh/100 km of the window negative, and
    the cost comes back as the re-acceleration in the post phase, hence both phases together.
    """
    rows = []
    for fam in _families(runs):
        if fam == "baseline":
            continue
        for s in _scenarios(runs):
            for pt in ("ev", "ice"):
                run, base = _get(runs, fam, s, pt), _get(runs, "baseline", s, pt)
                if run is None or not run.energy:
                    continue
                electric = pt == "ev"
                valid = all(run.valid(ph) for ph in ENERGY_PHASES if ph in run.metrics)
                e, km, n = _acc_energy(run, electric)
                be, bkm, bn = _acc_energy(base, electric) if base and base.energy else (math.nan, math.nan, 0)
                per_100 = e / km * 100.0 if km > 0 else math.nan
                base_100 = be / bkm * 100.0 if bkm and bkm > 0 else math.nan
                per_vehicle = e / n if n else math.nan
                base_vehicle = be / bn if bn else math.nan
                rows.append({
                    "family": fam, "scenario": s, "powertrain": pt, "unit": "kWh" if electric else "l",
                    "valid": valid, "per_100km": per_100, "baseline_per_100km": base_100,
                    "per_100km_change_pct": _pct(per_100, base_100) if valid else math.nan,
                    "per_vehicle": per_vehicle, "baseline_per_vehicle": base_vehicle,
                    "per_vehicle_change_pct": _pct(per_vehicle, base_vehicle) if valid else math.nan,
                    "distance_change_pct": _pct(km / n if n else math.nan, bkm / bn if bn else math.nan) if valid else math.nan,
                })
    return rows


def energy_attack_rows(rows: Sequence[dict]) -> list[dict]:
    """Per attack: mean change of the ACC energy per 100 km over the valid scenarios, EV vs ICE."""
    out = []
    for fam in dict.fromkeys(r["family"] for r in rows):
        row = {"family": fam}
        for pt in ("ev", "ice"):
            vals = [r["per_100km_change_pct"] for r in rows if r["family"] == fam and r["powertrain"] == pt and not math.isnan(r["per_100km_change_pct"])]
            row[f"{pt}_change_pct"] = sum(vals) / len(vals) if vals else math.nan
            row[f"{pt}_valid_scenarios"] = len(vals)
        out.append(row)
    return out


def _pct(value: float, ref: float) -> float:
    if math.isnan(value) or math.isnan(ref) or ref == 0:
        return math.nan
    return (value - ref) / abs(ref) * 100.0


# --------------------------------------------------------------------------- detection


def detection_rows(runs: dict[str, Run]) -> list[dict]:
    """Per run and detector, its detection_summary.csv row (definitions: sumo_attacks/core/scoring.py)."""
    rows = []
    for r in runs.values():
        for det, d in sorted(r.detection.items()):
            rows.append({
                "family": r.family, "scenario": r.scenario, "powertrain": r.powertrain, "detector": det,
                "detected": f"{d['detected']}/{d.get('detectable', d['attacked'])}", "not_detectable": int(_num(d.get("not_detectable")) or 0),
                "tpr": _num(d["tpr"]),
                "false_positives": f"{d['false_positives']}/{d['negatives']}", "fpr": _num(d["fpr"]),
                "pre_onset_alarms": int(_num(d.get("pre_onset_alarms")) or 0),
                "latency_s": _num(d["latency_s"]), "median_latency_s": _num(d.get("median_latency_s")),
                "max_latency_s": _num(d.get("max_latency_s")), "collision_after_onset_s": _num(d["collision_after_onset_s"]),
                "lead_s": _num(d["lead_s"]), "collider": d.get("collider", ""), "warning_s": _num(d.get("warning_s")),
                "_summary": d, "_vehicles": [v for v in r.detection_vehicles if v["detector"] == det],
            })
    order = {f: i for i, f in enumerate(_families(runs))}
    return sorted(rows, key=lambda x: (order[x["family"]], x["scenario"], x["powertrain"], x["detector"]))


def detection_attack_rows(rows: Sequence[dict]) -> list[dict]:
    """Per attack family and detector, over its scenarios and powertrains: `scoring.aggregate`,
    per run (mean of the runs' rates) and per vehicle (pooled counts) both."""
    from sumo_attacks.core.scoring import aggregate

    out = []
    for fam, det in dict.fromkeys((r["family"], r["detector"]) for r in rows):
        mine = [r for r in rows if r["family"] == fam and r["detector"] == det]
        a = aggregate([r["_summary"] for r in mine], [v for r in mine for v in r["_vehicles"]])
        kind = "baseline" if a["attacked_runs"] == 0 else "attacked"
        out.append({
            "family": fam, "detector": det, "runs": a["runs"],
            "detected": f"{a['detected']}/{a['detectable']}", "not_detectable": a["not_detectable"],
            "tpr_per_vehicle": a["tpr_per_vehicle"], "tpr_per_run": a["tpr_per_run"],
            "false_positives": f"{a[f'false_positives_{kind}']}/{a[f'negatives_{kind}']}",
            "fpr_per_vehicle": a[f"fpr_{kind}_per_vehicle"], "fpr_per_run": a[f"fpr_{kind}_per_run"],
            "pre_onset_alarms": a["pre_onset_alarms"],
            "median_latency_s": a["median_latency_s"], "max_latency_s": a["max_latency_s"],
            "median_first_latency_s": a["median_first_latency_s"],
            "collided_runs": a["collided_runs"], "detected_before_collision": a["detected_before_collision"],
            "collider_warned": a["collider_warned"], "median_warning_s": a["median_warning_s"],
        })
    return out


def _median(xs: Sequence[float]) -> float:
    xs = sorted(xs)
    if not xs:
        return math.nan
    n = len(xs)
    return xs[n // 2] if n % 2 else (xs[n // 2 - 1] + xs[n // 2]) / 2


def plot_detection_vs_collision(rows: Sequence[dict], out_path: Path) -> Path | None:
    """One line per run that collided: a bar from the onset to the first collision, a marker per detector's latency."""
    crashed = [r for r in rows if not math.isnan(r["collision_after_onset_s"])]
    runs = list(dict.fromkeys((r["family"], r["scenario"], r["powertrain"]) for r in crashed))
    if not runs:
        return None
    import matplotlib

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
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=120)
    plt.close(fig)
    return out_path


# --------------------------------------------------------------------------- mitigation


def mitigation_rows(runs: dict[str, Run], mitigated: dict[str, Run]) -> list[dict]:
    rows = []
    for rid, m in mitigated.items():
        run, base = runs.get(rid), _get(runs, "baseline", m.scenario, m.powertrain)
        if run is None:
            continue
        v_off = run.metric(ATTACK_PHASE, "v_avg_mps") if run.valid(ATTACK_PHASE) else math.nan
        v_on = m.metric(ATTACK_PHASE, "v_avg_mps") if m.valid(ATTACK_PHASE) else math.nan
        v_base = base.metric(ATTACK_PHASE, "v_avg_mps") if base else math.nan
        rows.append({
            "family": m.family, "scenario": m.scenario, "powertrain": m.powertrain,
            "collisions_off": run.collisions, "first_collision_off_s": run.first_collision_s if run.first_collision_s is not None else math.nan,
            "collisions_on": m.collisions, "first_collision_on_s": m.first_collision_s if m.first_collision_s is not None else math.nan,
            "avoided": run.collisions > 0 and m.collisions == 0,
            "v_avg_baseline_mps": v_base, "v_avg_off_mps": v_off, "v_avg_on_mps": v_on,
            "v_avg_cost_pct": -_pct(v_on, v_base),  # > 0: mitigated traffic slower than the baseline
        })
    order = {f: i for i, f in enumerate(_families(runs))}
    return sorted(rows, key=lambda x: (order.get(x["family"], 99), x["scenario"], x["powertrain"]))


# --------------------------------------------------------------------------- rendering


def _cell(x, digits: int = 2) -> str:
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return "---" if math.isnan(x) else f"{x:.{digits}f}"
    return str(x)


def _md(columns: Sequence[str], rows: Iterable[dict], digits: int = 2) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(r[c], digits) for c in columns) + " |" for r in rows]
    return "\n".join(lines)


def build(folder: Path) -> dict[str, list[dict]]:
    runs = read_runs(Path(folder) / "runs")
    mitigated = read_runs(Path(folder) / "mitigated")
    ssm = ssm_rows(runs)
    det = detection_rows(runs)
    energy = energy_rows(runs)
    return {
        "beyond_ssm": ssm,
        "beyond_ssm_attacks": ssm_attack_rows(ssm),
        "beyond_ssm_paper": ssm_paper_rows(ssm_attack_rows(ssm)),
        "beyond_energy": energy,
        "beyond_energy_attacks": energy_attack_rows(energy),
        "beyond_detection": det,
        "beyond_detection_attacks": detection_attack_rows(det),
        "beyond_mitigation": mitigation_rows(runs, mitigated),
    }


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


#: [percentage points] energy changes closer than this count as equal (and below it as no cost)
ENERGY_TOLERANCE_PCT = 0.5


def _costlier(row: dict) -> str:
    """Which powertrain the attack costs more energy, relatively: "ev", "ice", "tie", "neither"
    (both changes below ENERGY_TOLERANCE_PCT), or "" when one side has no valid scenario."""
    ev, ice = row.get("ev_change_pct", math.nan), row.get("ice_change_pct", math.nan)
    if math.isnan(ev) or math.isnan(ice):
        return ""
    if max(ev, ice) < ENERGY_TOLERANCE_PCT:
        return "neither"
    if abs(ev - ice) < ENERGY_TOLERANCE_PCT:
        return "tie"
    return "ev" if ev > ice else "ice"


def mitigation_attack_rows(rows: Sequence[dict]) -> list[dict]:
    """Per attack family and powertrain: mitigated runs, collisions avoided, mean V_avg cost."""
    out = []
    for fam, pt in dict.fromkeys((r["family"], r["powertrain"]) for r in rows):
        mine = [r for r in rows if r["family"] == fam and r["powertrain"] == pt]
        costs = [r["v_avg_cost_pct"] for r in mine if not math.isnan(r["v_avg_cost_pct"])]
        out.append({"family": fam, "powertrain": pt, "runs": len(mine), "collided_off": sum(r["collisions_off"] > 0 for r in mine),
                    "avoided": sum(bool(r["avoided"]) for r in mine),
                    "mean_v_avg_cost_pct": sum(costs) / len(costs) if costs else math.nan})
    return out


def write_beyond_report(folder: Path) -> dict[str, Path]:
    """DIR/beyond.md, DIR/<table>.csv and DIR/figures/detection_vs_collision.png."""
    folder = Path(folder)
    tables = build(folder)
    written: dict[str, Path] = {}
    for name, rows in tables.items():
        if rows:
            columns = tuple(c for c in rows[0] if not c.startswith("_"))  # "_" keys: the raw rows behind a table
            written[name] = write_text_atomic(folder / f"{name}.csv", csv_text(columns, rows))
    fig = plot_detection_vs_collision(tables["beyond_detection"], folder / "figures" / FIGURE_NAME)
    if fig:
        written["figure"] = fig
    text = "# Beyond the paper: SSM, energy, detection, mitigation\n\n" + render_sections(folder, tables, f"figures/{FIGURE_NAME}" if fig else None)
    written["report"] = write_text_atomic(folder / "beyond.md", text)
    return written
