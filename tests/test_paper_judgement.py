"""Every cell judged: cell agreement, the metric-change claims (AVA's among them), fragile claims, the report's rules."""

from __future__ import annotations

import csv

import pytest

from sumo_attacks.campaigns.experiments import ALTERNATIVES, PAPER_FAMILIES, POWERTRAINS, SCENARIOS, Experiment, family
from sumo_attacks.core import paper_data as paper
from sumo_attacks.reports import paper_judgement as judge
from sumo_attacks.reports.paper_claims import claims
from sumo_attacks.reports.paper_report import write_report
from sumo_attacks.reports.paper_tables import Outcome, Results, cell

PHASE_END = {"pre": 60.0, "during": 90.0, "post": 120.0}


def outcome(key, scenario, powertrain, collision_s=None, paper_attack=None):
    """The baseline at the paper's baseline values; an attack at the baseline values too (no effect),
    or at the paper's attack-table values when `paper_attack` names the attack."""
    metrics = {}
    for ph in PHASE_END:
        for m in ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s"):
            v = paper.baseline(scenario, powertrain, ph, m)
            if paper_attack:
                attack = family(key).attack
                t = paper.attack_table().get((attack, scenario, powertrain, ph, m))
                v = v if t is None else t
            metrics[(ph, m)] = v
    valid = {ph: collision_s is None or end <= collision_s for ph, end in PHASE_END.items()}
    return Outcome(Experiment(family(key), scenario, powertrain), collision_s, metrics, valid, ("6", "5") if collision_s else None)


def results(collisions=None, like_paper=()):
    collisions = collisions or {}
    keys = [f.key for f in PAPER_FAMILIES + ALTERNATIVES]
    return Results(outcome(k, s, pt, collisions.get((k, s, pt)), k if k in like_paper else None)
                   for k in keys for s in SCENARIOS for pt in POWERTRAINS)


# --------------------------------------------------------------------------- cells

@pytest.mark.parametrize(("metric", "ours", "theirs", "agrees"), [
    ("v_avg_mps", 15.00, 15.70, "yes"),   # 0.70 <= 5 % of 15.70 = 0.785
    ("v_avg_mps", 14.90, 15.70, "no"),    # 0.80 > 0.785
    ("vsd_mean_mps", 0.02, 0.06, "yes"),  # 0.04 <= floor 0.05
    ("vsd_mean_mps", 0.00, 0.06, "no"),   # 0.06 > floor 0.05
    ("thw_mean_s", 1.62, 1.60, "yes"),    # 0.02 <= floor 0.02 (5 % would be 0.08: max of the two)
    ("ssd_mean_m", None, None, "yes"),    # both '---'
    ("ssd_mean_m", None, 1.0, "no"),      # only ours '---'
    ("ssd_mean_m", 1.0, None, "no"),      # only the paper's '---'
])
def test_cell_agreement_under_the_stated_tolerance(metric, ours, theirs, agrees):
    assert judge.judge_cell(metric, ours, theirs)["agrees"] == agrees


def test_cell_differences_are_signed_and_relative():
    j = judge.judge_cell("v_avg_mps", 14.0, 15.0)
    assert j["abs_diff"] == -1.0 and j["rel_diff"] == pytest.approx(-1.0 / 15.0, abs=1e-4)
    assert judge.judge_cell("v_avg_mps", 1.0, 1.0, run_exists=False)["agrees"] == "n/a"


def test_no_negative_zero_anywhere():
    assert cell(-0.001) == "0.00" and cell(-0.01) == "-0.01"
    assert judge.fmt(-0.0004) == "+0.00" and judge.clean_zero(-0.00001, 4) == 0.0
    assert str(judge.clean_zero(-0.00001, 4)) == "0.0"


# --------------------------------------------------------------------------- metric-change claims

def by_id(cs):
    return {c.id: c for c in cs}


def test_ava_without_effect_is_not_reproduced():
    """Our AVA equals the baseline; the paper's raises EV V_avg during by 0.49 m/s: not reproduced."""
    cs = by_id(judge.change_claims(results()))
    c = cs["change-ava-ev-v_avg_mps-during"]
    assert c.paper_change == pytest.approx(15.49 - 15.00)
    assert c.ours_change == 0.0 and c.ours_direction == "=" and c.paper_direction == "+"
    assert c.reproduced is False
    assert cs["change-ava-ev-v_avg_mps-post"].reproduced is True  # the paper's +0.02 is within the floor: '=' both


def test_changes_as_the_paper_are_reproduced():
    cs = judge.change_claims(results(like_paper=("ava", "pa", "ma-9s")))
    assert cs and all(c.reproduced is True for c in cs), [c.id for c in cs if c.reproduced is not True]
    # every attack whose table prints during/post numbers has claims; DPDA, FA and BA print '---' there
    assert {c.attack for c in cs} == {"pa", "ava", "ma"}
    assert len(cs) == 3 * 2 * 4 * 2


@pytest.mark.parametrize(("paper_change", "ours_change", "verdict"), [
    (0.50, 0.26, True), (0.50, 0.24, False), (0.50, 1.00, True), (0.50, 1.01, False),
    (0.50, -0.50, False), (0.05, 0.0, True), (0.05, 0.50, False), (0.50, None, None),
])
def test_change_verdict_factor_and_direction(paper_change, ours_change, verdict):
    assert judge.change_verdict("v_avg_mps", paper_change, ours_change) is verdict


def test_collided_attack_phase_is_not_evaluable():
    cs = by_id(judge.change_claims(results({("pa", "IV", "ev"): 68.4})))
    assert cs["change-pa-ev-v_avg_mps-during"].reproduced is None
    assert cs["change-pa-ice-v_avg_mps-during"].reproduced is False  # our PA equals the baseline: no +1.30


def test_paper_pre_phase_inconsistency_is_found():
    found = judge.pre_phase_inconsistencies()
    assert any("DPDA IV EV pre mean SSD (m) 1.76 vs baseline 1.15" in f for f in found)
    assert not any(f.startswith("PA ") or f.startswith("AVA ") for f in found)


# --------------------------------------------------------------------------- fragile

def test_collision_within_half_a_second_of_the_window_edge_is_fragile():
    c = {("ba", s, pt): 70.0 for s in SCENARIOS for pt in POWERTRAINS}
    c[("ba", "I", "ice")] = 90.024
    cs = by_id(claims(results(c)))
    assert "0.024 s from the window edge 90 s" in cs["ba-all"].fragile
    assert cs["ava-none"].fragile == ""
    c[("ba", "I", "ice")] = 89.4  # 0.6 s before the edge
    assert by_id(claims(results(c)))["ba-all"].fragile == ""


# --------------------------------------------------------------------------- files

def test_tables_carry_agreement_and_claims_both_kinds(tmp_path):
    written = write_report(tmp_path, list(results().outcomes))
    rows = list(csv.DictReader(open(tmp_path / "attack_performance.csv")))
    assert {"abs_diff", "rel_diff", "agrees"} <= set(rows[0])
    ava = next(r for r in rows if r["attack"] == "ava" and r["powertrain"] == "ev" and r["phase"] == "during"
               and r["metric"] == "ssd_mean_m")
    assert ava["agrees"] == "no" and float(ava["abs_diff"]) == pytest.approx(1.10 - 2.30)
    base = list(csv.DictReader(open(tmp_path / "baseline.csv")))
    assert all(r["agrees"] == "yes" for r in base)  # the fixture's baseline is the paper's
    cl = list(csv.DictReader(open(tmp_path / "claims.csv")))
    kinds = {r["kind"] for r in cl}
    assert kinds == {"statement", "metric"}
    assert next(r for r in cl if r["id"] == "change-ava-ev-ssd_mean_m-during")["verdict"] == "not reproduced"
    text = written["report"].read_text()
    n_metric = sum(r["kind"] == "metric" for r in cl)
    n_metric_ok = sum(r["kind"] == "metric" and r["verdict"] == "reproduced" for r in cl)
    assert f"**{n_metric_ok} of {n_metric} reproduced**" in text
    assert "-0.00" not in text and "| |" not in text and "()" not in text
    assert "Li, Liu and Yang" in text and "## Scenarios" in text and "vehicles 5 and 6" in text


def test_every_figure_has_a_one_line_caption():
    from sumo_attacks.reports.paper_context import caption, render_figures

    assert caption("dpda-6s_IV.png").startswith("DPDA (6 s), Scenario IV: spacing and speed")
    assert caption("ba_I_spacetime.png").startswith("Space-time diagram, BA, Scenario I:")
    assert "no attack" in caption("baseline_III.png") and "window" not in caption("baseline_III.png")
    text = render_figures(["figures/ba_I.png", "figures/ba_I_spacetime.png"])
    assert "**Figure 2.** Space-time diagram, BA" in text and "(figures/ba_I_spacetime.png)" in text
    assert all("\n" not in caption(n) for n in ("ba_I.png", "ba_I_spacetime.png"))


def test_the_papers_repeated_collision_time_is_found():
    assert judge.repeated_stated_times() == ["DPDA IV/ICE and FA IV/EV both at 80.23 s"]
