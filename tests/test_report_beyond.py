"""The beyond-the-paper report sections from hand-made run folders (no SUMO)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sumo_attacks.reports.beyond_report import write_beyond_report
from sumo_attacks.reports.beyond_tables import (
    build, detection_attack_rows, energy_rows, mitigation_rows, read_runs, ssm_attack_rows, ssm_rows,
)

METRICS = "phase,start_s,end_s,v_avg_mps,vsd_mean_mps,ssd_mean_m,thw_mean_s,valid,min_ttc_s,max_drac_mps2,min_ttc_fleet_s,acc_kwh_per_100km,acc_l_per_100km,hdv_l_per_100km\n"
SUMMARY = "detector,onset_s,attacked,detected,tpr,negatives,false_positives,fpr,detection_s,latency_s,first_collision_s,collision_after_onset_s,lead_s\n"


def run(root: Path, rid: str, *, v: float, ttc: float, energy: float, valid: bool = True, collision: float | None = None,
        detection: float | None = None) -> None:
    d = root / rid
    d.mkdir(parents=True)
    ev = rid.endswith("_ev")
    e_ev, e_ice = (f"{energy}", "") if ev else ("", f"{energy}")
    (d / "metrics.csv").write_text(METRICS + f"during,60,90,{v},0,0,0,{'true' if valid else 'false'},{ttc},1.0,{ttc},{e_ev},{e_ice},6.0\n")
    (d / "collisions.csv").write_text("time_s,collider,victim,kind\n" + (f"{collision},2,1,collision\n" if collision else ""))
    attacked = 0 if rid.startswith("baseline") else 1
    if detection is not None:
        lead = (collision - detection) if collision else ""
        coll = collision if collision else ""
        after = (collision - 60.0) if collision else ""
        (d / "detection_summary.csv").write_text(
            SUMMARY + f"consistency,60,{attacked},{attacked},{attacked or ''},1,0,0.0,{detection},{detection - 60.0},{coll},{after},{lead}\n")
    # energy.csv: two ACC vehicles and an HDV, 5.5 km each in each of the during and post phases,
    # at `energy` kWh or l per 100 km
    unit_e = energy * 5.5 / 100.0
    lines = ["phase,vehicle_id,vehicle_type,distance_m,electricity_kwh,regenerated_kwh,fuel_l,kwh_per_100km,l_per_100km"]
    for phase in ("during", "post"):
        for vid, vtype in (("1", "ACC"), ("6", "ACC"), ("2", "HDV")):
            e_kwh, fuel = (unit_e, 0.0) if ev else (0.0, unit_e)
            lines.append(f"{phase},{vid},{vtype},5500,{e_kwh},0,{fuel},,")
    (d / "energy.csv").write_text("\n".join(lines) + "\n")
    (d / "run.json").write_text("{}\n")


@pytest.fixture
def folder(tmp_path):
    runs, mit = tmp_path / "runs", tmp_path / "mitigated"
    run(runs, "baseline_I_ev", v=15.0, ttc=50.0, energy=10.0, detection=60.0)
    run(runs, "baseline_I_ice", v=14.0, ttc=60.0, energy=6.0, detection=60.0)
    run(runs, "ba_I_ev", v=17.0, ttc=0.0, energy=16.0, valid=False, collision=69.0, detection=60.1)
    run(runs, "ba_I_ice", v=15.0, ttc=1.5, energy=6.6, detection=60.2)
    run(mit, "ba_I_ev", v=14.0, ttc=3.0, energy=11.0)
    run(mit, "ba_I_ice", v=13.3, ttc=4.0, energy=6.1)
    return tmp_path


def test_read_runs_parses_ids_and_collisions(folder):
    runs = read_runs(folder / "runs")
    assert set(runs) == {"baseline_I_ev", "baseline_I_ice", "ba_I_ev", "ba_I_ice"}
    assert runs["ba_I_ev"].family == "ba" and runs["ba_I_ev"].scenario == "I" and runs["ba_I_ev"].first_collision_s == 69.0
    assert runs["ba_I_ice"].first_collision_s is None


def test_ssm_shorter_is_the_powertrain_that_collides(folder):
    rows = ssm_rows(read_runs(folder / "runs"))
    assert [(r["family"], r["shorter_ttc"]) for r in rows] == [("ba", "ev")]
    assert ssm_attack_rows(rows)[0]["scenarios_ev_shorter"] == 1


def test_energy_change_against_baseline_and_invalid_phase(folder):
    rows = {r["powertrain"]: r for r in energy_rows(read_runs(folder / "runs"))}
    # ICE-ACC: 6.6 l/100 km vs 6.0 in the baseline -> +10 %; per vehicle (same distance) the same
    assert rows["ice"]["per_100km"] == pytest.approx(6.6)
    assert rows["ice"]["per_100km_change_pct"] == pytest.approx(10.0)
    assert rows["ice"]["per_vehicle_change_pct"] == pytest.approx(10.0)
    assert math.isnan(rows["ev"]["per_100km_change_pct"])  # the EV run collided inside the window


def test_mitigation_avoided_and_cost(folder):
    rows = {r["powertrain"]: r for r in mitigation_rows(read_runs(folder / "runs"), read_runs(folder / "mitigated"))}
    assert rows["ev"]["avoided"] is True and rows["ice"]["avoided"] is False
    assert rows["ev"]["v_avg_cost_pct"] == pytest.approx((15.0 - 14.0) / 15.0 * 100.0)


def test_detection_rates_and_lead(folder):
    tables = build(folder)
    by_family = {r["family"]: r for r in detection_attack_rows(tables["beyond_detection"])}
    assert by_family["ba"]["collided_runs"] == 1 and by_family["ba"]["detected_before_collision"] == 1
    assert by_family["baseline"]["mean_fpr"] == 0.0


def test_write_beyond_report(folder):
    written = write_beyond_report(folder)
    text = written["report"].read_text()
    assert "Mitigation avoided the collisions of 1 of the 1 runs" in text
    assert written["figure"].is_file() and written["figure"].stat().st_size > 1000


def test_split_settings_takes_the_beyond_keys_and_refuses_non_booleans():
    from sumo_attacks.campaigns.beyond import split_settings
    from sumo_attacks.core.errors import ConfigError

    rest, flags = split_settings({"scenario": "paper-I", "devices": True, "mitigation": False, "delay_s": 6.0})
    assert rest == {"scenario": "paper-I", "delay_s": 6.0} and flags == {"devices": True, "mitigation": False}
    with pytest.raises(ConfigError):
        split_settings({"devices": "yes"})


def test_paper_shorter_ttc_column_beside_the_ssm_one(folder):
    from sumo_attacks.core import paper_data as paper
    from sumo_attacks.reports.beyond_tables import paper_mark, ssm_paper_rows

    marks = paper.risk_classification()
    for attack in ("dpda", "fa", "ba", "pa"):
        ev, ice = (marks[attack].marks[("shorter_time_to_collision", pt)] for pt in ("ev", "ice"))
        assert paper_mark(attack) == ("ev" if ev == "yes" else "ice" if ice == "yes" else "---")
    rows = ssm_paper_rows(ssm_attack_rows(ssm_rows(read_runs(folder / "runs"))))
    assert [(r["attack"], r["paper_shorter_ttc"], r["ssm_shorter_ttc"], r["agrees"]) for r in rows] == [("ba", "ev", "ev", "yes")]
    flipped = ssm_paper_rows([{"family": "ba", "shorter_ttc": "ice", "ev_min_ttc_s": 1.0, "ice_min_ttc_s": 0.5,
                               "scenarios_ev_shorter": 0, "scenarios_ice_shorter": 1},
                              {"family": "pa", "shorter_ttc": "ice", "ev_min_ttc_s": 3.0, "ice_min_ttc_s": 2.0,
                               "scenarios_ev_shorter": 0, "scenarios_ice_shorter": 1}])
    assert [(r["attack"], r["agrees"]) for r in flipped] == [("pa", ""), ("ba", "no")]  # the paper has no PA mark


def test_costlier_powertrain_ignores_changes_within_the_tolerance():
    from sumo_attacks.reports.beyond_tables import ENERGY_TOLERANCE_PCT, _costlier

    assert _costlier({"ev_change_pct": -11.1, "ice_change_pct": 51.4}) == "ice"
    assert _costlier({"ev_change_pct": 12.0, "ice_change_pct": 4.1}) == "ev"
    assert _costlier({"ev_change_pct": 0.0, "ice_change_pct": -0.0}) == "neither"
    assert _costlier({"ev_change_pct": 5.0, "ice_change_pct": 5.0 + ENERGY_TOLERANCE_PCT / 2}) == "tie"
    assert _costlier({"ev_change_pct": math.nan, "ice_change_pct": 3.0}) == ""


def test_sections_render_the_tables_numbers(folder):
    from sumo_attacks.reports.beyond_report import render_sections

    text = render_sections(folder, heading_level=3)
    assert "### Shorter time to collision, from SUMO's SSM device" in text
    assert "| ba | ba | ev | ev | yes | 0.00 | 1.50 | 1 | 0 |" in text  # from the runs' min_ttc_s (0 and 1.5)
    assert "| ba | ev | 1 | 1 | 1 | 6.7 |" in text  # mitigation per attack: V_avg 14 vs 15 m/s -> 6.7 %
