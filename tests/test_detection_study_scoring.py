"""The detection study's scoring (reports/detection_study.py: f1_rows, score_job) on hand-written logs, no SUMO:
each group alone as `detect` scores it, each compared family pooled with its network's control, and a
broken log costs only the groups that read it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from sumo_attacks.core.attacker_types import GENUINE
from sumo_attacks.reports.detection_study import StudyRun, f1_rows
from sumo_attacks.run.message_log import read_log, score_logs, score_messages
from test_message_log import _write

COUNTS = ("positives", "negatives", "tp", "fp", "fn")


def _runs(tmp_path: Path) -> list[StudyRun]:
    """Two runs of an offset family (+40 m, +30 m from 2 s), one of a second family, one control run
    (+25 m from 3 s, whose records the control pooling relabels genuine)."""
    specs = [("offset-a", "offset", 2.0, 40.0, True), ("offset-b", "offset", 2.0, 30.0, True),
             ("other-a", "offset", 1.0, 45.0, True), ("control-a", "truth", 3.0, 25.0, False)]
    runs = []
    for rid, attack, start_s, gap_m, compare in specs:
        _write(tmp_path / rid / "messages", fake_from=start_s, fake_gap_m=gap_m)
        runs.append(StudyRun(rid, "ring", rid.split("-")[0], attack, rid, str(tmp_path / rid), compare=compare))
    return runs


def _table(rows, network, family):
    return {r["detector"]: [r[k] for k in COUNTS] for r in rows if r["network"] == network and r["family"] == family}


def test_groups_alone_and_pooled_with_the_control_are_scored_as_detect_does(tmp_path):
    runs = _runs(tmp_path)
    rows, notes = f1_rows(tmp_path / "out", runs)
    assert not notes
    offset = [tmp_path / "offset-a", tmp_path / "offset-b"]
    expected = {s["detector"]: [s[k] for k in COUNTS] for s in score_logs(offset)}
    assert _table(rows, "ring", "offset") == expected
    # pooled with the control: the control's fakes are negatives now (genuine), its genuine ones too
    control = [dataclasses.replace(m, stream="c0:" + m.stream, code=GENUINE) for m in read_log(tmp_path / "control-a")]
    attack = [dataclasses.replace(m, stream=f"a{i}:" + m.stream) for i, d in enumerate(offset) for m in read_log(d)]
    pooled = {s["detector"]: [s[k] for k in COUNTS] for s in score_messages(attack + control) if s["attacker_type"] != GENUINE}
    got = _table(rows, "ring+control", "offset")
    assert got == pooled
    assert all(got[d][1] == expected[d][1] + 40 for d in got)  # the control's 40 records joined the negatives
    assert [r["runs"] for r in rows if r["network"] == "ring+control" and r["family"] == "offset"] == [3] * len(got)
    # rows in order: every group alone (the control too), then each compared family with the control
    order = list(dict.fromkeys((r["network"], r["family"]) for r in rows))
    assert order == [("ring", "offset"), ("ring", "other"), ("ring", "control"), ("ring+control", "offset"),
                     ("ring+control", "other")]
    assert (tmp_path / "out" / "scores" / "ring+control_other" / "scores.csv").is_file()


def test_a_broken_log_costs_only_the_groups_that_read_it(tmp_path):
    runs = _runs(tmp_path)
    good, _ = f1_rows(tmp_path / "good", runs)
    broken = tmp_path / "offset-b" / "messages" / "traceJSON-7-13-A0-0-0.json"
    broken.write_text(broken.read_text() + "{not json\n")
    rows, notes = f1_rows(tmp_path / "out", runs)
    assert [n.split(":")[0] for n in notes] == ["ring offset", "ring+control offset"]
    assert all("traceJSON-7-13-A0-0-0.json" in n and "line 81" in n for n in notes)
    assert _table(rows, "ring", "other") == _table(good, "ring", "other")
    assert _table(rows, "ring+control", "other") == _table(good, "ring+control", "other")
    assert not _table(rows, "ring", "offset") and not _table(rows, "ring+control", "offset")
    # a broken control: each family alone is still scored, none pooled with it
    broken.write_text(broken.read_text().replace("{not json\n", ""))
    control = tmp_path / "control-a" / "messages" / "traceGroundTruthJSON-0.json"
    control.write_text("[]\n")
    rows, notes = f1_rows(tmp_path / "out2", runs)
    assert _table(rows, "ring", "offset") == _table(good, "ring", "offset")
    assert not any(r["network"] == "ring+control" for r in rows)
    assert sorted(n.split(":")[0] for n in notes) == ["ring control", "ring+control offset", "ring+control other"]
