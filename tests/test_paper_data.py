"""The transcribed paper numbers (sumo_attacks.core.paper_data) match the LaTeX source cell by cell."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from sumo_attacks.core import paper_data as paper

# the seed paper's LaTeX source is not part of the repository; point SUMO_ATTACKS_PAPER_TEX at it
# (default: shared/seed/paper.tex beside the checkout, where the project's machines keep it)
PAPER_TEX = Path(os.environ.get(
    "SUMO_ATTACKS_PAPER_TEX", str(Path(__file__).resolve().parents[2] / "shared" / "seed" / "paper.tex")))
needs_tex = pytest.mark.skipif(not PAPER_TEX.is_file(), reason=f"the paper's LaTeX source is not on this machine ({PAPER_TEX}): its numbers cannot be compared with data/paper_results.toml")

METRIC_BY_LATEX = {"V_": "v_avg_mps", "VSD": "vsd_mean_mps", "SSD": "ssd_mean_m", "THW": "thw_mean_s"}


def _tex() -> str:
    return PAPER_TEX.read_text(encoding="utf-8")


def _table(caption_words: str) -> str:
    """The body of the first table environment whose caption contains caption_words."""
    text = _tex()
    at = text.index(caption_words)
    start = text.rindex("\\begin{table", 0, at)
    end = text.index("\\end{table", at)
    return text[start:end]


def _rows(body: str) -> list[list[str]]:
    """Data rows (split on &) of a tabular; the row terminator \\\\ is dropped."""
    rows = []
    for line in body.splitlines():
        if "&" not in line or "\\\\" not in line:
            continue
        cells = [c.strip() for c in line.split("\\\\")[0].split("&")]
        rows.append(cells)
    return rows


def _metric(cell: str) -> str | None:
    for token, metric in METRIC_BY_LATEX.items():
        if token in cell:
            return metric
    return None


def _number(cell: str) -> float | None:
    cell = cell.strip().strip("{}")
    return None if cell == "---" else float(cell)


def _multirow(cell: str) -> str | None:
    found = re.search(r"\\multirow\{\d+\}\{\*\}\{\s*([^}]*)\}", cell)
    return found.group(1).strip() if found else None


@needs_tex
def test_baseline_table_matches_every_cell_of_the_latex_table():
    table = paper.baseline_table()
    seen = 0
    scenario = None
    for cells in _rows(_table("Baseline performance of EVs")):
        scenario = _multirow(cells[0]) or scenario
        metric = _metric(cells[1])
        if metric is None:
            continue
        values = [_number(c) for c in cells[2:8]]
        keys = [(pt, ph) for pt in paper.POWERTRAINS for ph in paper.PHASES]
        for (powertrain, phase), value in zip(keys, values):
            assert table[(scenario, powertrain, phase, metric)] == pytest.approx(value, abs=1e-9)
            seen += 1
    assert seen == len(table) == 4 * 2 * 3 * 4


@needs_tex
def test_six_attack_table_matches_every_cell_including_missing_values():
    table = paper.attack_table()
    seen = 0
    attack = scenario = None
    for cells in _rows(_table("Comparative performance of EVs and ICE vehicles under various")):
        attack = (_multirow(cells[0]) or attack or "").lower() or None
        scenario = _multirow(cells[1]) or scenario
        metric = _metric(cells[2])
        if metric is None:
            continue
        keys = [(pt, ph) for pt in paper.POWERTRAINS for ph in paper.PHASES]
        for (powertrain, phase), cell in zip(keys, cells[3:9]):
            expected = _number(cell)
            got = table[(attack, scenario, powertrain, phase, metric)]
            if expected is None:
                assert got is None
            else:
                assert got == pytest.approx(expected, abs=1e-9)
            seen += 1
    assert seen == len(table) == 6 * 2 * 3 * 4
    assert paper.attack_scenarios()["ba"] == "I"


@needs_tex
def test_dpda_collision_table_matches_latex():
    table = paper.dpda_collision_table()
    rows = [c for c in _rows(_table("Collision status across simulation scenarios")) if c[0].isdigit()]
    assert len(rows) == 3
    for cells in rows:
        for scenario, cell in zip(paper.SCENARIOS, cells[1:5]):
            assert table[(int(cells[0]), scenario)] == ("Yes" in cell)
    assert len(table) == 12


@needs_tex
def test_risk_classification_matches_latex_marks():
    rows = paper.risk_classification()
    marks = {"\\checkmark": "yes", "": "no", "---": "no-collision", "$\\times$": "not-evaluable"}
    risk_class = None
    seen = set()
    for line in _table("Risk-based classification").splitlines():
        # the class label sits on its own line above its first attack row
        found = re.search(r"(Low|Variable|High)-risk attack", line)
        if found:
            risk_class = found.group(1).lower()
        if "&" not in line or "\\\\" not in line:
            continue
        cells = [c.strip() for c in line.split("\\\\")[0].split("&")]
        attack = cells[1].lower()
        if attack not in paper.ATTACKS:
            continue
        row = rows[attack]
        assert row.risk_class == risk_class
        keys = [(col, pt) for col in paper.RISK_COLUMNS for pt in paper.POWERTRAINS]
        for key, cell in zip(keys, cells[2:12]):
            assert row.marks[key] == marks[cell], (attack, key)
        seen.add(attack)
    assert seen == set(paper.ATTACKS) == set(rows)


@needs_tex
@pytest.mark.parametrize(
    ("attack", "scenario", "powertrain", "pattern"),
    [
        ("dpda", "IV", "ev", r"collisions manifested at ([\d.]+) seconds for EVs"),
        ("dpda", "IV", "ice", r"seconds for EVs and ([\d.]+) seconds for ICE"),
        ("fa", "IV", "ice", r"collision onset at ([\d.]+) seconds"),
        ("fa", "IV", "ev", r"collision occurrence delayed until ([\d.]+) seconds"),
        ("ba", "I", "ev", r"\$([\d.]+)\$ seconds for EVs"),
        ("ba", "I", "ice", r"\$([\d.]+)\$ seconds for ICE"),
    ],
)
def test_collision_times_match_the_text(attack, scenario, powertrain, pattern):
    stated = float(re.search(pattern, _tex()).group(1))
    assert paper.collision_time_s(attack, f"paper-{scenario}", powertrain) == pytest.approx(stated)


@needs_tex
def test_idm_table_by_reference_matches_latex_rows():
    idm = paper.idm_table()
    body = _table("IDM parameter sets for different vehicle types")
    names = ("accel_mps2", "decel_mps2", "delta", "min_gap_m", "tau_s", "max_speed_mps")
    for cells in _rows(body):
        if cells[0] in idm:
            for name, cell in zip(names, cells[1:7]):
                assert idm[cells[0]][name] == pytest.approx(float(cell))


def test_lookup_helpers_and_unknown_scenario():
    assert paper.baseline("paper-III", "ice", "post", "ssd_mean_m") == paper.baseline_table()[
        ("III", "ice", "post", "ssd_mean_m")
    ]
    assert paper.collision_time_s("pa", "IV", "ev") is None
    with pytest.raises(paper.ConfigError):
        paper.scenario_label("paper-V")


def test_tables_are_complete_without_the_latex_source():
    """Runs everywhere (no paper.tex needed): shapes and keys of what the loader returns."""
    base = paper.baseline_table()
    assert set(base) == {
        (s, pt, ph, m) for s in paper.SCENARIOS for pt in paper.POWERTRAINS for ph in paper.PHASES for m in paper.METRICS
    }
    attacks = paper.attack_table()
    assert len(attacks) == 6 * 2 * 3 * 4
    missing = {k[0] for k, v in attacks.items() if v is None}
    assert missing == {"dpda", "fa", "ba"}  # the attacks with collisions have '---' cells
    assert all(attacks[(a, paper.attack_scenarios()[a], pt, "pre", m)] is not None
               for a in paper.ATTACKS for pt in paper.POWERTRAINS for m in paper.METRICS)
    assert {k for k, v in paper.dpda_collision_table().items() if v} == {(6, "IV"), (8, "IV"), (9, "IV")}
    assert {a: r.risk_class for a, r in paper.risk_classification().items()} == {
        "pa": "low", "ma": "low", "ava": "low", "dpda": "variable", "fa": "variable", "ba": "high",
    }
    assert len(paper.collision_times()) == 6
    assert set(paper.idm_table()) == {"EV-ACC", "ICE-ACC", "HDV"}
