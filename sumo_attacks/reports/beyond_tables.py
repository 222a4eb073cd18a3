"""The beyond-the-paper tables, from run folders (devices + detection in runs/<id>/, mitigation in mitigated/<id>/).

- `ssm_rows`: the paper's "shorter time to collision" column from SUMO's SSM device: per attack
  and scenario, the minimum TTC of the attacked vehicles and their followers in the attack
  window, EV vs ICE, and which powertrain comes closer to a collision;
- `energy_rows`: the energy cost of each attack, EV (kWh/100 km) vs ICE (l/100 km), of the ACC
  vehicles in the attack window, relative to the same scenario's baseline;
- `detection_rows`: per attack and detector, the detection latency after the onset next to the
  time from onset to the first collision, with the true and false positive rates (the baseline
  runs give the false-positive rate);
- `mitigation_rows`: collisions with and without mitigation and the cost in V_avg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from sumo_attacks.campaigns.experiments import SCENARIOS, TABLE_FAMILY, beyond_families
from sumo_attacks.core import paper_data as paper
from sumo_attacks.core.scoring import aggregate
from sumo_attacks.reports.run_folder import number as _num
from sumo_attacks.reports.run_folder import run_folders

ATTACK_PHASE = "during"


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
    for rf in run_folders(folder):
        parts = rf.name.rsplit("_", 2)
        if len(parts) != 3:
            continue
        run = Run(rf.name, *parts)
        run.metrics = dict(rf.metrics_by_phase)
        run.detection = {r["detector"]: r for r in rf.detection}
        run.detection_vehicles = rf.detection_vehicles
        run.energy = rf.energy
        run.collisions = len(rf.collisions)
        run.first_collision_s = min((_num(c["time_s"]) for c in rf.collisions), default=None)
        out[run.id] = run
    return out


def _families(runs: dict[str, Run]) -> list[str]:
    seen: list[str] = []
    for r in runs.values():
        if r.family not in seen:
            seen.append(r.family)
    order = {f.key: i for i, f in enumerate(beyond_families())}
    return sorted(seen, key=lambda k: (order.get(k, len(order)), k))


def _get(runs, family, scenario, pt) -> Run | None:
    return runs.get(f"{family}_{scenario}_{pt}")


def _scenarios(runs) -> list[str]:
    return sorted({r.scenario for r in runs.values()}, key=lambda s: SCENARIOS.index(s) if s in SCENARIOS else 9)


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




def build(folder: Path) -> dict[str, list[dict]]:
    """Every beyond-the-paper table of DIR (runs/ and mitigated/): name -> rows."""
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
