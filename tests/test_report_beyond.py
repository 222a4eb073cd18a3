"""The beyond-the-paper report sections from hand-made run folders (no SUMO)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sumo_attacks.reports.beyond_report import render_sections, write_beyond_report
from sumo_attacks.reports.beyond_tables import (
    build, detection_attack_rows, energy_rows, mitigation_rows, read_runs, ssm_attack_rows, ssm_rows,
)

METRICS = "phase,start_s,end_s,v_avg_mps,vsd_mean_mps,ssd_mean_m,thw_mean_s,valid,min_ttc_s,max_drac_mps2,min_ttc_fleet_s,acc_kwh_per_100km,acc_l_per_100km,hdv_l_per_100km\n"

def summary_csv(detection: dict, collision: float | None) -> str:
    """A detection_summary.csv of one consistency row: `detection` gives the counts and the detection time."""
    from sumo_attacks.run.detection import SUMMARY_COLUMNS
    from sumo_attacks.run.outputs import csv_text

    nan = math.nan
    d = {"attacked": 0, "not_detectable": 0, "detectable": 0, "detected": 0, "negatives": 0, "false_positives": 0,
         "detection_s": nan, "warning_s": nan, **detection}
    crash = collision if collision else nan
    row = {c: nan for c in SUMMARY_COLUMNS}
    row.update(d, detector="consistency", onset_s=60.0, not_detectable_detected=0, pre_onset_alarms=d.get("pre_onset_alarms", 0),
               tpr=d["detected"] / d["detectable"] if d["detectable"] else nan,
               fpr=d["false_positives"] / d["negatives"] if d["negatives"] else nan,
               latency_s=d["detection_s"] - 60.0, first_collision_s=crash, collision_after_onset_s=crash - 60.0,
               lead_s=crash - d["detection_s"], collider=d.get("collider", ""), collider_attacked=bool(d.get("collider")),
               collider_alarm_s=crash - d["warning_s"])
    return csv_text(SUMMARY_COLUMNS, [row])


def run(root: Path, rid: str, *, v: float, ttc: float, energy: float, valid: bool = True, collision: float | None = None,
        detection: dict | None = None) -> None:
    d = root / rid
    d.mkdir(parents=True)
    ev = rid.endswith("_ev")
    e_ev, e_ice = (f"{energy}", "") if ev else ("", f"{energy}")
    (d / "metrics.csv").write_text(METRICS + f"during,60,90,{v},0,0,0,{'true' if valid else 'false'},{ttc},1.0,{ttc},{e_ev},{e_ice},6.0\n")
    (d / "collisions.csv").write_text("time_s,collider,victim,kind\n" + (f"{collision},2,1,collision\n" if collision else ""))
    if detection is not None:
        (d / "detection_summary.csv").write_text(summary_csv(detection, collision))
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
    # baseline: 1 false positive of 5 clean vehicles (EV), 0 of 3 (ICE); BA: EV 1 of 1 detected, its
    # collider warned 8.9 s before the crash; ICE 1 of 3 detectable targets detected, 1 more not detectable
    run(runs, "baseline_I_ev", v=15.0, ttc=50.0, energy=10.0, detection={"negatives": 5, "false_positives": 1})
    run(runs, "baseline_I_ice", v=14.0, ttc=60.0, energy=6.0, detection={"negatives": 3})
    run(runs, "ba_I_ev", v=17.0, ttc=0.0, energy=16.0, valid=False, collision=69.0,
        detection={"attacked": 1, "detectable": 1, "detected": 1, "detection_s": 60.1, "collider": "1", "warning_s": 8.9})
    run(runs, "ba_I_ice", v=15.0, ttc=1.5, energy=6.6,
        detection={"attacked": 4, "not_detectable": 1, "detectable": 3, "detected": 1, "detection_s": 60.2, "pre_onset_alarms": 1})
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


def test_detection_rates_per_run_and_per_vehicle(folder):
    tables = build(folder)
    by_family = {r["family"]: r for r in detection_attack_rows(tables["beyond_detection"])}
    ba, base = by_family["ba"], by_family["baseline"]
    assert ba["detected"] == "2/4" and ba["not_detectable"] == 1 and ba["pre_onset_alarms"] == 1
    assert ba["tpr_per_vehicle"] == pytest.approx(2 / 4) and ba["tpr_per_run"] == pytest.approx((1.0 + 1 / 3) / 2)
    assert base["false_positives"] == "1/8"
    assert base["fpr_per_vehicle"] == pytest.approx(1 / 8) and base["fpr_per_run"] == pytest.approx((0.2 + 0.0) / 2)
    assert ba["collided_runs"] == 1 and ba["detected_before_collision"] == 1
    assert ba["collider_warned"] == 1 and ba["median_warning_s"] == pytest.approx(8.9)
    text = render_sections(folder)
    assert "| ba | consistency | 2 | 2/4 | 1 | 0.50 | 0.67 | 0/0 | --- | --- | 1 |" in text
    assert "| baseline | consistency | 2 | 0/0 | 0 | --- | --- | 1/8 | 0.12 | 0.10 | 0 |" in text


def test_write_beyond_report(folder):
    written = write_beyond_report(folder)
    text = written["report"].read_text()
    assert "Mitigation avoided the collisions of 1 of the 1 runs" in text
    assert written["figure"].is_file() and written["figure"].stat().st_size > 1000


def test_a_figure_drawn_beforehand_is_embedded_and_not_drawn_again(folder):
    """reproduce draws the figure in a worker (draw_figure) and hands its path to the report; with no
    figure drawn the report embeds none, even where an older figure file lies in the folder."""
    from sumo_attacks.reports.beyond_report import FIGURE_NAME, draw_figure

    drawn = draw_figure(folder)
    assert drawn == folder / "figures" / FIGURE_NAME and drawn.stat().st_size > 1000
    drawn.write_bytes(b"drawn before")  # a second drawing would overwrite it
    written = write_beyond_report(folder, figure=drawn, draw=False)
    assert written["figure"] == drawn and drawn.read_bytes() == b"drawn before"
    assert f"(figures/{FIGURE_NAME})" in written["report"].read_text()
    written = write_beyond_report(folder, figure=None, draw=False)  # nothing drawn: the stale file is not linked
    assert "figure" not in written and FIGURE_NAME not in written["report"].read_text()
    assert write_beyond_report(folder)["figure"].read_bytes() != b"drawn before"  # the default draws


def test_the_beyond_switches_are_booleans_in_run_settings():
    from sumo_attacks.core.errors import ConfigError
    from sumo_attacks.run.config import from_settings

    config = from_settings({"scenario": "paper-I", "devices": True, "mitigation": True, "delay_s": 6.0, "attack": "dpda"})
    assert config.devices and config.mitigation and config.detection  # mitigation implies detection
    assert config.plan.params_dict == {"delay_s": 6.0}
    with pytest.raises(ConfigError) as exc:
        from_settings({"scenario": "paper-I", "devices": "yes"})
    assert exc.value.field == "devices" and "true or false" in exc.value.problem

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


def test_a_run_folder_whose_run_json_is_not_a_finished_runs_record_is_left_out_with_a_warning(folder, caplog):
    """Before, a garbage run.json (or a failed run's) counted as a finished run of the report."""
    (folder / "runs" / "ba_I_ice" / "run.json").write_text("garbage\n")
    (folder / "runs" / "baseline_I_ice" / "run.json").write_text('{"status": "failed"}\n')
    with caplog.at_level("WARNING", logger="sumo_attacks.reports.run_folder"):
        runs = read_runs(folder / "runs")
    assert set(runs) == {"baseline_I_ev", "ba_I_ev"}
    assert sum("not a finished run's record" in r.getMessage() for r in caplog.records) == 2
