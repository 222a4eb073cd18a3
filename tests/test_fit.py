"""`reproduce --fit`: the residual of a reading (pure, on hand-made outcomes) and its report section."""

from __future__ import annotations

import pytest

from sumo_attacks.campaigns.experiments import Experiment, family
from sumo_attacks.campaigns.fit import MISS_PENALTY, READINGS, readings, residual_terms
from sumo_attacks.reports.fit_report import render_fit_section
from sumo_attacks.core import paper_data as paper
from sumo_attacks.reports import paper_judgement as judge
from sumo_attacks.reports.paper_tables import Outcome

PHASE_END = {"pre": 60.0, "during": 90.0, "post": 120.0}


def outcome(attack, pt, collision_s=None, shift=0.0):
    """The paper's attack-table cells (its baseline where it prints '---'), shifted by `shift` tolerances."""
    s = paper.attack_scenarios()[attack]
    metrics = {}
    for ph in PHASE_END:
        for m in ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s"):
            v = paper.attack_table()[(attack, s, pt, ph, m)]
            v = paper.baseline(s, pt, ph, m) if v is None else v
            metrics[(ph, m)] = v + shift * judge.tolerance(m, v)
    valid = {ph: collision_s is None or end <= collision_s for ph, end in PHASE_END.items()}
    key = {"dpda": "dpda-6s", "ma": "ma-9s"}.get(attack, attack)
    return Outcome(Experiment(family(key), s, pt), collision_s, metrics, valid)


def test_the_papers_own_numbers_have_zero_residual():
    assert residual_terms("ava", {pt: outcome("ava", pt) for pt in ("ev", "ice")}) == [0.0] * 16


def test_cells_count_in_tolerances_and_are_capped():
    assert residual_terms("ava", {pt: outcome("ava", pt, shift=2.0) for pt in ("ev", "ice")}) == pytest.approx([2.0] * 16)
    assert set(residual_terms("ava", {pt: outcome("ava", pt, shift=50.0) for pt in ("ev", "ice")})) == {MISS_PENALTY}


def test_collisions_count_as_status_and_time():
    # BA in I: the paper collides for both (EV at 63.03 s, ICE at 88.83 s)
    assert paper.collision_time_s("ba", "I", "ice") == 88.83
    terms = residual_terms("ba", {"ev": outcome("ba", "ev", 65.03), "ice": outcome("ba", "ice", 80.0)})
    assert terms == pytest.approx([2.0, 8.83])  # EV 2 s late, ICE 8.83 s early
    terms = residual_terms("ba", {"ev": outcome("ba", "ev", 65.03), "ice": outcome("ba", "ice")})
    assert terms == pytest.approx([2.0, MISS_PENALTY])  # ICE did not collide, the paper's did
    # AVA never collides in the paper: a collision of ours is a miss, and its invalid post cells too
    terms = residual_terms("ava", {"ev": outcome("ava", "ev", 100.0), "ice": outcome("ava", "ice")})
    assert terms.count(MISS_PENALTY) == 4 + 1 and len(terms) == 17


def test_the_search_is_bounded_and_starts_from_the_default():
    rs = readings()
    assert len(rs) == sum(len(v) for v in READINGS.values()) <= 24  # 2 runs each: a few minutes on 2 cores
    for attack in READINGS:
        default = next(r for r in rs if r.attack == attack and r.index == 0)
        key = {"dpda": "dpda-6s", "ma": "ma-9s"}.get(attack, attack)
        assert dict(default.params) == family(key).params_dict and default.simulator == ()


def test_fit_section_shows_best_beside_default(tmp_path):
    (tmp_path / "fit.csv").write_text(
        "attack,reading,params,default,best,residual,terms,ev_first_collision_s,ice_first_collision_s,error\n"
        "ava,fit-ava-0,k=0.002,yes,no,3.59,16,,,\n"
        "ava,fit-ava-2,k=0.2,no,yes,3.39,16,,,\n", encoding="utf-8")
    text = render_fit_section(tmp_path)
    assert "## Which reading reproduces the paper best" in text
    assert "| AVA | k=0.002 | 3.59 | k=0.2 | 3.39 | 2 |" in text
    assert render_fit_section(tmp_path / "nothing") == ""


@pytest.mark.sumo
def test_fit_runs_the_readings_and_scores_them(tmp_path):
    """FA only (2 readings, 4 short runs): the residual follows from the runs' own collisions."""
    import csv

    from sumo_attacks.campaigns.fit import run_fit

    rows = run_fit(tmp_path, workers=2, attacks=["fa"])
    assert [r["params"] for r in rows] == ["mode=equation", "mode=hold"]
    assert list(csv.DictReader(open(tmp_path / "fit.csv")))[1]["params"] == "mode=hold"
    for r in rows:  # the paper: FA in IV collides for both powertrains (ICE 75.8 s, EV 80.23 s)
        terms = []
        for pt, t_paper in (("ev", 80.23), ("ice", 75.8)):
            t = r[f"{pt}_first_collision_s"]
            terms.append(MISS_PENALTY if t is None else abs(t - t_paper))
        assert r["residual"] == pytest.approx(sum(terms) / 2, abs=1e-3) and r["terms"] == 2
    assert sum(r["best"] == "yes" for r in rows) == 1
    best = next(r for r in rows if r["best"] == "yes")
    assert best["residual"] == min(r["residual"] for r in rows)
