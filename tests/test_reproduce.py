"""The reproduction: report builders on small synthetic results (pure), and one reduced real run."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from sumo_attacks.core import paper_data as paper
from sumo_attacks.campaigns.experiments import (
    ALTERNATIVES, PAPER_FAMILIES, POWERTRAINS, SCENARIOS, Experiment, family, paper_experiments, select,
)
from sumo_attacks.campaigns.reproduce import reproduce
from sumo_attacks.reports.paper_claims import claims
from sumo_attacks.reports.paper_report import build_tables, render_markdown, write_report
from sumo_attacks.reports.paper_tables import (
    MISSING, Outcome, Results, attack_performance_rows, cell, comparison_marks, risk_class, risk_rows,
)

PHASE_END = {"pre": 60.0, "during": 90.0, "post": 120.0}
LEVEL = {"ev": {"v_avg_mps": 15.0, "vsd_mean_mps": 0.2, "ssd_mean_m": 0.5, "thw_mean_s": 1.6},
         "ice": {"v_avg_mps": 11.0, "vsd_mean_mps": 1.0, "ssd_mean_m": 3.0, "thw_mean_s": 2.2}}


def outcome(key: str, scenario: str, powertrain: str, collision_s: float | None = None, scale: float = 1.0) -> Outcome:
    exp = Experiment(family(key), scenario, powertrain)
    metrics = {}
    for ph in PHASE_END:
        for m, v in LEVEL[powertrain].items():
            if key == "baseline":
                v = paper.baseline(scenario, powertrain, ph, m)
            metrics[(ph, m)] = v * scale
    valid = {ph: collision_s is None or end <= collision_s for ph, end in PHASE_END.items()}
    return Outcome(exp, collision_s, metrics, valid, ("6", "5") if collision_s else None)


def synthetic(collisions: dict[tuple[str, str, str], float], families=None) -> Results:
    keys = families or [f.key for f in PAPER_FAMILIES + ALTERNATIVES]
    return Results(outcome(k, s, pt, collisions.get((k, s, pt))) for k in keys for s in SCENARIOS for pt in POWERTRAINS)


def paper_like() -> dict:
    """Collisions as the paper reports them (DPDA and FA in IV, BA everywhere)."""
    c = {}
    for pt in POWERTRAINS:
        for k in ("dpda-6s", "dpda-8s", "dpda-9s", "fa"):
            c[(k, "IV", pt)] = 80.0
        for s in SCENARIOS:
            c[("ba", s, pt)] = 70.0 if pt == "ev" else 88.0
    return c


def by_id(cs):
    return {c.id: c for c in cs}


# --------------------------------------------------------------------------- rules

@pytest.mark.parametrize(("collided", "expected"), [
    ({"I": False, "II": False, "III": False, "IV": False}, "low"),
    ({"I": False, "II": False, "III": False, "IV": True}, "variable"),
    ({"I": True, "II": False, "III": True, "IV": False}, "variable"),
    ({"I": True, "II": True, "III": True, "IV": True}, "high"),
    ({"I": True, "II": None, "III": True, "IV": True}, None),
])
def test_risk_class_rules(collided, expected):
    assert risk_class(collided) == expected


def test_risk_rows_per_powertrain_and_dpda_union_over_delays():
    c = paper_like()
    c[("dpda-8s", "II", "ice")] = 85.0  # one delay, one scenario, one powertrain
    c[("pa", "IV", "ev")] = 68.0
    rows = {r["families"]: r for r in risk_rows(synthetic(c))}
    dpda = rows["dpda-6s+dpda-8s+dpda-9s"]
    assert (dpda["ev_collided"], dpda["ice_collided"]) == ("IV", "II,IV")
    assert dpda["ev_class"] == dpda["ice_class"] == "variable"
    assert (rows["pa"]["ev_class"], rows["pa"]["ice_class"]) == ("variable", "low")
    assert rows["ba"]["ev_class"] == rows["ba"]["ice_class"] == "high"
    assert rows["ava"]["ev_class"] == "low"
    assert rows["fa-hold"]["ev_class"] == "low"  # alternatives get their own rows


def test_invalid_phases_render_as_dashes_and_valid_ones_as_numbers():
    assert cell(None) == MISSING and cell(1.234) == "1.23"
    o = outcome("fa", "IV", "ice", collision_s=75.8)
    assert o.value("pre", "v_avg_mps") == 11.0
    assert o.value("during", "v_avg_mps") is None and o.value("post", "thw_mean_s") is None
    late = outcome("ba", "I", "ice", collision_s=90.02)  # after the during phase ends: during stays valid
    assert late.value("during", "v_avg_mps") == 11.0 and late.value("post", "v_avg_mps") is None
    results = synthetic(paper_like())
    rows = attack_performance_rows(results)
    fa_ice = {(r["phase"], r["metric"]): r["ours"] for r in rows if r["attack"] == "fa" and r["powertrain"] == "ice"}
    assert fa_ice[("pre", "v_avg_mps")] == 11.0 and fa_ice[("during", "v_avg_mps")] is None
    md = render_markdown(results, build_tables(results))
    fa_line = next(line for line in md.splitlines() if line.startswith("| FA | IV | V_avg"))
    assert fa_line.count("---") == 4 * 2  # during and post, EV and ICE, ours and the paper's
    assert "11.00 (11.08)" in fa_line
    pa_line = next(line for line in md.splitlines() if line.startswith("| PA | IV | V_avg"))
    assert "---" not in pa_line


def test_comparison_marks_follow_the_metrics():
    marks = comparison_marks(synthetic(paper_like()), ("pa",))
    assert marks["higher_average_speed"] == ("yes", "no")  # EV 15 m/s vs ICE 11 m/s
    assert marks["greater_velocity_stability"] == ("yes", "no")  # lower VSD
    assert marks["more_cohesive_platoon"] == ("yes", "no")  # lower THW
    assert marks["shorter_time_to_collision"] == ("no-collision", "no-collision")
    ba = comparison_marks(synthetic(paper_like()), ("ba",))
    assert ba["shorter_time_to_collision"] == ("yes", "no")  # EV 70 s before ICE 88 s
    assert ba["post_attack_recovery"] == ("not-evaluable", "not-evaluable")  # collided everywhere


# --------------------------------------------------------------------------- claim verdicts

def test_claims_all_reproduced_when_the_runs_behave_like_the_paper():
    c = paper_like()
    for pt in POWERTRAINS:  # the paper's DPDA: 8 and 9 s collide earlier than 6 s
        c[("dpda-8s", "IV", pt)] = 78.0
        c[("dpda-9s", "IV", pt)] = 77.0
    c[("dpda-6s", "IV", "ev")], c[("dpda-6s", "IV", "ice")] = 85.73, 80.23
    c[("fa", "IV", "ev")], c[("fa", "IV", "ice")] = 80.23, 75.8
    cs = by_id(claims(synthetic(c)))
    for cid in ("dpda-iv", "dpda-others", "dpda-6s-order", "dpda-monotone", "pa-none", "fa-iv", "fa-order",
                "ba-all", "ba-order", "ava-none", "ma-none", "ma-less-severe", "risk-pa", "risk-fa", "risk-ba",
                "risk-dpda", "risk-ma", "risk-ava", "baseline-level"):
        assert cs[cid].reproduced is True, (cid, cs[cid].measured)


def test_pa_claim_names_the_source_reading_and_shows_the_alternative():
    c = paper_like()
    c[("pa", "IV", "ev")] = 68.41
    cs = by_id(claims(synthetic(c)))
    pa = cs["pa-none"]
    assert pa.reproduced is False
    assert "68.41" in pa.measured
    assert "source_offset" in pa.hinges_on
    assert "no collision" in pa.alternative and "j = i-2" in pa.alternative
    assert cs["risk-pa"].reproduced is False and "EV low" in cs["risk-pa"].alternative


def test_fa_claim_shows_the_hold_reading_outcome():
    c = paper_like()
    for pt in POWERTRAINS:
        del c[("fa", "IV", pt)]
    c[("fa-hold", "IV", "ice")] = 82.3
    cs = by_id(claims(synthetic(c)))
    assert cs["fa-iv"].reproduced is False
    assert "mode=hold" in cs["fa-iv"].hinges_on
    assert "IV/ICE 82.30 s" in cs["fa-iv"].alternative
    assert cs["fa-order"].reproduced is None  # no FA collision to order


def test_baseline_claim_fails_when_the_levels_are_off():
    res = Results([outcome("baseline", s, pt, scale=1.1) for s in SCENARIOS for pt in POWERTRAINS])
    cs = by_id(claims(res))
    assert cs["baseline-level"].reproduced is False and "10.0%" in cs["baseline-level"].measured
    assert "dpda-iv" not in cs  # no DPDA runs: no DPDA claims


def test_write_report_writes_every_table(tmp_path):
    written = write_report(tmp_path, list(synthetic(paper_like()).outcomes))
    for name in ("baseline", "dpda_collisions", "attack_performance", "collision_times", "risk_classification",
                 "ev_ice_comparison", "claims"):
        assert (tmp_path / f"{name}.csv").is_file(), name
    rows = list(csv.DictReader(open(tmp_path / "attack_performance.csv")))
    fa = [r for r in rows if r["attack"] == "fa" and r["phase"] == "during"]
    assert fa and all(r["ours"] == MISSING for r in fa)
    assert "## The paper's claims" in written["report"].read_text()


@pytest.mark.parametrize(("extra", "words"), [
    (["--workers", "0"], ("--workers", "at least 1")),
    (["--only", "baseline,teleport"], ("--only", "teleport", "unknown experiment family")),
    (["--workers", "two"], ("--workers", "invalid int")),
])
def test_reproduce_bad_input_is_one_line_and_exit_2(capsys, tmp_path, extra, words):
    from sumo_attacks.cli import main

    out = tmp_path / "out"
    code = main(["reproduce", "--out", str(out), "--no-progress", *extra])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sumo-attacks") and "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not (out / "runs").exists()


def test_experiment_list_is_the_papers():
    exps = paper_experiments(include_alternatives=False)
    assert len(exps) == 9 * 4 * 2  # baseline, DPDA x 3, PA, FA, BA, AVA, MA; 4 scenarios x 2 powertrains
    assert len({e.id for e in exps}) == len(exps)
    dpda = sorted({e.family.params_dict["delay_s"] for e in exps if e.family.attack == "dpda"})
    assert dpda == [6.0, 8.0, 9.0]
    ma = {e.family.params_dict["delay_s"] for e in exps if e.family.attack == "ma"}
    assert ma == {9.0}
    assert {e.family.attack for e in exps} == {"none", "dpda", "pa", "fa", "ba", "ava", "ma"}
    alts = {e.family.key for e in paper_experiments()} - {e.family.key for e in exps}
    assert "fa-hold" in alts
    hold = next(e for e in paper_experiments() if e.family.key == "fa-hold")
    assert hold.settings() == {"scenario": f"paper-{hold.scenario}", "powertrain": hold.powertrain, "attack": "fa", "mode": "hold"}


# --------------------------------------------------------------------------- reduced real reproduction

GOLDEN = Path(__file__).parent / "golden" / "ring" / "reproduce"


def _metrics(run_dir: Path) -> dict:
    return {r["phase"]: r for r in csv.DictReader(open(run_dir / "metrics.csv"))}


def _assert_figure_draws_the_runs(runs: Path, out: Path) -> None:
    """The BA figure, drawn again in this process and read back before it is closed: the attacked
    vehicle's speed line is its FCD (every PLOT_EVERY-th sample), the collision marker sits at
    collisions.csv's first collision."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sumo_attacks.reports import figures as figs
    from sumo_attacks.run.fcd_metrics import find_fcd
    from sumo_attacks.sumo.fcd import iter_fcd

    kept: list = []
    original_close = plt.close
    plt.close = lambda fig=None: kept.append(fig)
    try:
        figs.plot_figure(runs / "ba_I_ev", runs / "ba_I_ice", out, "BA, Scenario I")
    finally:
        plt.close = original_close
    (fig,) = kept
    for row, pt in enumerate(POWERTRAINS):
        speed_ax = fig.axes[2 * row + 1]
        (line,) = [ln for ln in speed_ax.lines if ln.get_label() == "veh 1 (attacked)"]
        rows = list(csv.DictReader(open(runs / f"ba_I_{pt}" / "collisions.csv")))
        contact = min(float(r["time_s"]) for r in rows if "1" in (r["collider"], r["victim"]))
        # the curve is the FCD's every PLOT_EVERY-th sample up to vehicle 1's first contact, then that contact
        fcd = [(s.time_s, s.speed_mps) for s in iter_fcd(find_fcd(runs / f"ba_I_{pt}"))
               if s.vehicle_id == "1" and s.time_s <= contact + 1e-9]
        expected = fcd[::figs.PLOT_EVERY] + ([fcd[-1]] if (len(fcd) - 1) % figs.PLOT_EVERY else [])
        assert list(line.get_xdata()) == pytest.approx([t for t, _ in expected])
        assert list(line.get_ydata()) == pytest.approx([v for _, v in expected])
        assert line.get_xdata()[-1] == pytest.approx(contact, abs=0.034) and contact < 119.0  # it ends at contact, not at the end
        first = float(rows[0]["time_s"])
        (marker,) = [ln for ln in speed_ax.lines if ln.get_label().startswith("first collision")]
        assert marker.get_xdata()[0] == pytest.approx(first, abs=0.034) and f"{first:.2f} s" in marker.get_label()
    original_close(fig)


@pytest.mark.sumo
def test_reduced_reproduction_agrees_with_its_runs(tmp_path):
    experiments = select(paper_experiments(), ["baseline", "ba"], ["I"])
    assert len(experiments) == 4
    result = reproduce(tmp_path, workers=2, experiments=experiments, progress=False)
    assert not result.failed
    assert (tmp_path / "report.md").is_file()
    names = [Path(f).name for f in result.figures]
    assert names == ["ba_I.png", "ba_I_spacetime.png", "detection_vs_collision.png"]
    assert sorted(names) == sorted(p.name for p in (tmp_path / "figures").glob("*.png"))  # the count is the files'
    for name in names[:2]:
        png = tmp_path / "figures" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    _assert_figure_draws_the_runs(tmp_path / "runs", tmp_path / "redrawn.png")
    # the CSV tables carry the runs' own numbers
    base = [r for r in csv.DictReader(open(tmp_path / "baseline.csv")) if r["scenario"] == "I"]
    assert len(base) == 2 * 3 * 4
    for r in base:
        m = _metrics(tmp_path / "runs" / f"baseline_I_{r['powertrain']}")[r["phase"]]
        assert float(r["ours"]) == pytest.approx(float(m[r["metric"]]), abs=1e-6)
        assert float(r["paper"]) == paper.baseline("I", r["powertrain"], r["phase"], r["metric"])
    times = {(r["family"], r["powertrain"]): r for r in csv.DictReader(open(tmp_path / "collision_times.csv"))}
    for pt in POWERTRAINS:
        ba = times[("ba", pt)]
        first = list(csv.DictReader(open(tmp_path / "runs" / f"ba_I_{pt}" / "collisions.csv")))[0]
        assert float(ba["first_collision_s"]) == pytest.approx(float(first["time_s"]))
        assert times[("baseline", pt)]["first_collision_s"] == ""
        assert _metrics(tmp_path / "runs" / f"ba_I_{pt}")["post"]["valid"] == "false"
    md = (tmp_path / "report.md").read_text()
    ev_t = float(times[("ba", "ev")]["first_collision_s"])
    assert f"{ev_t:.2f} s (63.03 s)" in md
    assert "![" in md and "(figures/ba_I_spacetime.png)" in md and "**Figure 2.** Space-time diagram" in md
    assert "ba-order" in md and not math.isnan(ev_t)
    import json

    timing = json.loads((tmp_path / "reproduce.json").read_text())
    assert sorted(timing["runs"]) == sorted(e.id for e in experiments)
    # the beyond report's figure is drawn in the pool too, once every run is done, and counted with the figures
    assert all(r["cpu_s"] > 0 for r in timing["runs"].values())
    assert sorted(timing["figures"]) == ["ba_I.png", "detection_vs_collision.png"]
    assert (tmp_path / "figures" / "detection_vs_collision.png").is_file()
    assert "(figures/detection_vs_collision.png)" in md
    assert result.cpu_s == pytest.approx(timing["cpu_s"], abs=0.01)


@pytest.mark.sumo
def test_reduced_reproduction_beyond_sections_agree_with_the_runs(tmp_path):
    """The SSM, energy, detection and mitigation sections of a real (reduced) reproduction carry
    the runs' own CSV numbers, and BA (which collides in Scenario I) gets its mitigated twins."""
    from sumo_attacks.run.devices import DEVICE_COLUMNS
    from sumo_attacks.run.outputs import METRICS_COLUMNS

    experiments = select(paper_experiments(), ["baseline", "ba"], ["I"])
    result = reproduce(tmp_path, workers=2, experiments=experiments, progress=False, figures=False)
    assert not result.failed
    for e in experiments:
        run = tmp_path / "runs" / e.id
        assert tuple(open(run / "metrics.csv").readline().strip().split(",")) == METRICS_COLUMNS + DEVICE_COLUMNS
        assert (run / "energy.csv").is_file() and (run / "detection_summary.csv").is_file()
    # SSM: the per-scenario table is the runs' during-phase min TTC; the paper column row follows the collisions
    ssm = {r["family"]: r for r in csv.DictReader(open(tmp_path / "beyond_ssm.csv"))}
    closeness = {}  # (first collision, min TTC): the earlier collision, else the smaller minimum TTC
    for pt in POWERTRAINS:
        m = _metrics(tmp_path / "runs" / f"ba_I_{pt}")["during"]
        assert float(ssm["ba"][f"{pt}_min_ttc_s"]) == pytest.approx(float(m["min_ttc_s"]))
        first = float(list(csv.DictReader(open(tmp_path / "runs" / f"ba_I_{pt}" / "collisions.csv")))[0]["time_s"])
        closeness[pt] = (first, float(m["min_ttc_s"]))
    expected = "ev" if closeness["ev"] < closeness["ice"] else "ice" if closeness["ice"] < closeness["ev"] else "tie"
    assert ssm["ba"]["shorter_ttc"] == expected
    paper_row = list(csv.DictReader(open(tmp_path / "beyond_ssm_paper.csv")))
    assert [r["attack"] for r in paper_row] == ["ba"] and paper_row[0]["paper_shorter_ttc"] == "ev"
    md = (tmp_path / "report.md").read_text()
    assert "## Shorter time to collision, from SUMO's SSM device" in md
    assert f"| ba | ba | ev | {paper_row[0]['ssm_shorter_ttc']} | {paper_row[0]['agrees']} |" in md
    # energy: the baseline's ACC kWh/100 km over during + post, summed from its energy.csv
    rows = [r for r in csv.DictReader(open(tmp_path / "runs" / "baseline_I_ev" / "energy.csv"))
            if r["phase"] in ("during", "post") and r["vehicle_type"] != "HDV"]
    kwh = sum(float(r["electricity_kwh"]) for r in rows)
    km = sum(float(r["distance_m"]) for r in rows) / 1000.0
    energy = {(r["family"], r["powertrain"]): r for r in csv.DictReader(open(tmp_path / "beyond_energy.csv"))}
    assert float(energy[("ba", "ev")]["baseline_per_100km"]) == pytest.approx(kwh / km * 100.0)
    # the distance-weighted mean of the during and post rates: between the golden rates of the two phases
    golden = {r["phase"]: float(r["acc_kwh_per_100km"]) for r in csv.DictReader(open(GOLDEN / "baseline_I_ev" / "metrics.csv"))}
    low, high = sorted((golden["during"], golden["post"]))
    assert low - 1e-6 <= kwh / km * 100.0 <= high + 1e-6
    assert "## Energy cost of each attack, EV vs ICE" in md
    # mitigation: both BA runs collided, so both were run again with the mitigation
    assert sorted(r.id for r in result.mitigated) == ["ba_I_ev", "ba_I_ice"]
    mit = {r["powertrain"]: r for r in csv.DictReader(open(tmp_path / "beyond_mitigation.csv"))}
    for pt in POWERTRAINS:
        off = list(csv.DictReader(open(tmp_path / "runs" / f"ba_I_{pt}" / "collisions.csv")))
        on = list(csv.DictReader(open(tmp_path / "mitigated" / f"ba_I_{pt}" / "collisions.csv")))
        assert int(mit[pt]["collisions_off"]) == len(off) > 0 and int(mit[pt]["collisions_on"]) == len(on)
        assert mit[pt]["avoided"] == ("true" if not on else "false")
    avoided = sum(r["avoided"] == "true" for r in mit.values())
    assert f"Mitigation avoided the collisions of {avoided} of the 2 runs that collided without it." in md
    # detection: one row per detector and run, and the figure of the runs that collided
    det = list(csv.DictReader(open(tmp_path / "beyond_detection.csv")))
    assert len(det) == 3 * len(experiments)
    summary = {r["detector"]: r for r in csv.DictReader(open(tmp_path / "runs" / "ba_I_ev" / "detection_summary.csv"))}
    for r in det:
        if (r["family"], r["powertrain"]) == ("ba", "ev"):
            assert float(r["latency_s"]) == pytest.approx(float(summary[r["detector"]]["latency_s"]))
    assert (tmp_path / "figures" / "detection_vs_collision.png").stat().st_size > 10_000
    import json

    assert sorted(json.loads((tmp_path / "reproduce.json").read_text())["mitigated"]) == ["ba_I_ev", "ba_I_ice"]


def test_reproduce_keeps_a_figures_fcd_only_where_a_figure_reads_it():
    from sumo_attacks.campaigns.reproduce import reproduce_fcd_settings
    from sumo_attacks.reports.figures import FIGURES

    for e in paper_experiments():
        drawn = (e.family.key, e.scenario) in FIGURES
        assert reproduce_fcd_settings(e, False) == ({"fcd": "gzip", "fcd_attributes": "figures"} if drawn else {"fcd": "drop"})
        assert reproduce_fcd_settings(e, True) == {"fcd": "drop"}  # a mitigated twin is drawn nowhere
        for mode in ("keep", "gzip", "drop"):  # asked for: the full FCD (or none) everywhere
            assert reproduce_fcd_settings(e, False, mode) == {"fcd": mode}
    assert sum((e.family.key, e.scenario) in FIGURES for e in paper_experiments()) == 2 * len(FIGURES)


@pytest.mark.parametrize(("run_json", "metrics_row", "words"), [
    ("garbage\n", None, "run.json: not a finished run's record"),
    ('{"status": "failed"}\n', None, "run.json: not a finished run's record"),
    ('{"first_collision_s": "69"}\n', None, "run.json: not a finished run's record"),
    ('{"first_collision_s": null}\n', "during,60,90,fast,0,0,0,true", "metrics.csv: malformed"),
])
def test_a_run_folder_that_is_not_a_finished_run_is_a_failed_outcome_not_a_run_without_collision(
        tmp_path, run_json, metrics_row, words):
    """Before, `reproduce --report-only` counted a garbage run.json as a run that did not collide,
    and a malformed metrics.csv was a traceback."""
    from sumo_attacks.reports.paper_tables import read_outcome

    folder = tmp_path / "ba_I_ev"
    folder.mkdir()
    (folder / "run.json").write_text(run_json)
    row = metrics_row or "during,60,90,15.0,0.1,0.2,1.5,true"
    (folder / "metrics.csv").write_text("phase,start_s,end_s,v_avg_mps,vsd_mean_mps,ssd_mean_m,thw_mean_s,valid\n" + row + "\n")
    (folder / "collisions.csv").write_text("time_s,collider,victim,kind\n")
    got = read_outcome(Experiment(family("ba"), "I", "ev"), folder)
    assert got.error and words in got.error and not got.collided
    (folder / "run.json").write_text('{"first_collision_s": 69.0}\n')  # the same folder as a finished run
    (folder / "metrics.csv").write_text("phase,start_s,end_s,v_avg_mps,vsd_mean_mps,ssd_mean_m,thw_mean_s,valid\n"
                                        "during,60,90,15.0,0.1,0.2,1.5,true\n")
    good = read_outcome(Experiment(family("ba"), "I", "ev"), folder)
    assert not good.error and good.collided and good.value("during", "v_avg_mps") == 15.0
