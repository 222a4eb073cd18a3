"""`sumo-attacks study detection --quick`: its tables agree with the logs and runs they come from (issue 16, item 4)."""

from __future__ import annotations

import csv
import math
from collections import Counter
from pathlib import Path

import pytest

from sumo_attacks.cli import main
from sumo_attacks.core.severity import CLASSES
from sumo_attacks.run.message_log import score_logs

COUNTS = ("positives", "negatives", "tp", "fp", "fn")


def rows(path: Path) -> list[dict]:
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def number(text: str) -> float:
    return math.nan if text in ("", "nan") else float(text)


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("study") / "out"
    assert main(["study", "detection", "--quick", "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    return out


def group_dirs(study: Path) -> dict[tuple[str, str], list[Path]]:
    out: dict[tuple[str, str], list[Path]] = {}
    for r in rows(study / "runs.csv"):
        out.setdefault((r["network"], r["family"]), []).append(Path(r["run_dir"]))
    return out


@pytest.mark.sumo
def test_f1_table_is_what_detect_gives_on_the_same_logs(study):
    f1 = rows(study / "f1.csv")
    groups = group_dirs(study)
    assert {(n, f) for n in ("ring", "grid") for f in ("dpda-6s", "pa", "truth-control")} == set(groups)
    checked = 0
    for (network, family), dirs in groups.items():
        fresh = {r["detector"]: r for r in score_logs(dirs)}
        table = [r for r in f1 if r["network"] == network and r["family"] == family]
        assert sorted(r["detector"] for r in table) == ["consistency", "plausibility", "residual"]
        for r in table:
            s = fresh[r["detector"]]
            assert int(r["attacker_type"]) == s["attacker_type"] != 0
            assert (r["control"] == "true") == (family == "truth-control")
            assert [int(r[k]) for k in COUNTS] == [s[k] for k in COUNTS], (network, family, r["detector"])
            tp, fp, fn = (int(r[k]) for k in ("tp", "fp", "fn"))
            if tp:  # F1 from the counts
                assert number(r["f1"]) == pytest.approx(2 * tp / (2 * tp + fp + fn), abs=1e-6)
            checked += 1
    assert checked == 18
    # the study's own scores.csv of a group is the same table
    written = {r["detector"]: r for r in rows(study / "scores" / "ring_pa" / "scores.csv")}
    for r in (r for r in f1 if r["network"] == "ring" and r["family"] == "pa"):
        assert [written[r["detector"]][k] for k in COUNTS] == [r[k] for k in COUNTS]


@pytest.mark.sumo
def test_control_rows_take_their_negatives_from_the_truth_control(study):
    f1 = {(r["network"], r["family"], r["detector"]): {k: (int(v) if k in COUNTS else v) for k, v in r.items()}
          for r in rows(study / "f1.csv")}
    for network in ("ring", "grid"):
        for family in ("dpda-6s", "pa"):
            for det in ("consistency", "plausibility", "residual"):
                own, pooled, control = f1[network, family, det], f1[network + "+control", family, det], f1[network, "truth-control", det]
                if network == "grid":  # only taken-over vehicles log there, all inside the window
                    assert own["negatives"] == control["negatives"] == 0
                assert pooled["negatives"] == own["negatives"] + control["positives"] + control["negatives"] > 0
                assert (pooled["tp"], pooled["fn"]) == (own["tp"], own["fn"])
                # the control's alarms on the truth are false positives
                assert pooled["fp"] == own["fp"] + control["tp"] + control["fp"]
                assert pooled["veremi_closest"] == {"dpda-6s": "time delay", "pa": "congestion Sybil"}[family]
    assert f1["grid", "truth-control", "residual"]["veremi_closest"] == ""


@pytest.mark.sumo
def test_severity_histogram_counts_the_runs_classes(study):
    expected: Counter = Counter()
    for (network, family), dirs in group_dirs(study).items():
        for d in dirs:
            expected[network, family, rows(d / "severity.csv")[0]["severity"]] += 1
    table = rows(study / "severity.csv")
    assert len(table) == 6
    for r in table:
        counts = {c: int(r[c]) for c in CLASSES}
        assert counts == {c: expected[r["network"], r["family"], c] for c in CLASSES}
        assert int(r["runs"]) == sum(counts.values()) == len(group_dirs(study)[r["network"], r["family"]])
    for control in (r for r in table if r["family"] == "truth-control"):
        assert int(control["non-effective"]) == int(control["runs"]) == 1  # fed the truth: no input deviated
    md = (study / "study.md").read_text(encoding="utf-8")
    assert "| ring | PA | 1 |" in md
    assert (study / "detection_study.png").stat().st_size > 10_000


@pytest.mark.sumo
def test_pooled_logs_add_up(study):
    """Logs of several runs reuse messageIDs: pooling two runs must not mix their records."""
    dpda, pa = group_dirs(study)["ring", "dpda-6s"][0], group_dirs(study)["ring", "pa"][0]
    alone = {(r["attacker_type"], r["detector"]): r for p in (dpda, pa) for r in score_logs([p])}
    pooled = score_logs([dpda, pa])
    assert len(pooled) == 6
    for r in pooled:
        single = alone[r["attacker_type"], r["detector"]]
        assert (r["tp"], r["fn"], r["positives"]) == (single["tp"], single["fn"], single["positives"])
        assert r["fp"] == sum(alone[code, r["detector"]]["fp"] for code in (20, 21))


def test_unknown_scenario_is_one_line_and_exit_2(capsys, tmp_path):
    assert main(["study", "detection", "--scenarios", "I,V", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--scenarios" in err and "V" in err
    assert not (tmp_path / "o").exists()


def test_unknown_family_is_one_line_and_exit_2(capsys, tmp_path):
    assert main(["study", "detection", "--families", "dpda-7s", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--families" in err and "dpda-7s" in err


def test_default_study_has_every_run_once_and_each_validates(tmp_path):
    from sumo_attacks.cli import build_parser
    from sumo_attacks.campaigns import study_detection as sd
    from sumo_attacks.run.config import from_settings

    args = build_parser().parse_args(["study", "detection", "--out", str(tmp_path / "o")])
    chosen = sd.options(args)
    cfg = tmp_path / "grid.sumocfg"
    cfg.write_text("<configuration/>", encoding="utf-8")
    pairs = sd.tasks(chosen, tmp_path / "o", cfg)
    n_fam = len(sd.DEFAULT_FAMILIES)
    assert len(pairs) == (n_fam + 1) * (4 * 2 + len(sd.DEFAULT_SEEDS))
    assert len({t.id for t, _ in pairs}) == len(pairs)
    for task, run in pairs:
        config = from_settings(task.settings)  # validated as a run would be, nothing is run
        assert config.messages == "veremi-gz"  # the default --logs gzip
        assert config.plan.attack == run.attack
        assert run.compare == (run.family != sd.CONTROL_FAMILY)
    assert {from_settings(t.settings).messages for t, _ in sd.tasks(chosen, tmp_path / "o", cfg, "keep")} == {"veremi"}
    assert {from_settings(t.settings).messages for t, _ in sd.tasks(chosen, tmp_path / "o", cfg, "drop")} == {"veremi-gz"}


@pytest.mark.sumo
def test_groups_scored_in_parallel_give_the_rows_of_one_process(study, tmp_path):
    """The study scores its groups in a process pool (--workers 2); one process, in order, gives the same f1.csv rows."""
    from sumo_attacks.reports.detection_study import StudyRun, f1_rows

    runs = [StudyRun(r["id"], r["network"], r["family"], r["attack"], r["family"], r["run_dir"], r["scenario"], r["powertrain"],
                     compare=r["family"] != "truth-control") for r in rows(study / "runs.csv")]
    serial, notes = f1_rows(tmp_path, runs)  # the builtin map: one group after the other, here
    assert not notes
    table = rows(study / "f1.csv")
    assert len(serial) == len(table) > 0
    for mine, theirs in zip(serial, table):
        assert (mine["network"], mine["family"], mine["detector"]) == (theirs["network"], theirs["family"], theirs["detector"])
        assert [mine[k] for k in COUNTS] == [int(theirs[k]) for k in COUNTS]
        assert number(theirs["f1"]) == pytest.approx(mine["f1"], abs=1e-6, nan_ok=True)


@pytest.mark.sumo
def test_logs_kept_gzipped_plain_or_dropped_give_the_same_tables(study, tmp_path):
    """--logs gzip (the fixture's default), keep and drop: the same F1 rows; the logs as each says."""
    ring = [r for r in rows(study / "f1.csv") if r["network"].startswith("ring")]
    for dpda in group_dirs(study)["ring", "dpda-6s"]:  # the default keeps the JSON files gzip-compressed
        names = [p.name for p in (dpda / "messages").iterdir()]
        assert any(n.startswith("traceJSON-") for n in names)
        assert all(n.endswith(".json.gz") for n in names if n.startswith("trace"))
    for mode in ("keep", "drop"):
        out = tmp_path / mode
        assert main(["study", "detection", "--quick", "--no-grid", "--logs", mode, "--out", str(out), "--workers", "2",
                     "--no-progress"]) == 0
        assert [r for r in rows(out / "f1.csv") if r["network"].startswith("ring")] == ring, mode
        logs = [Path(r["run_dir"]) / "messages" for r in rows(out / "runs.csv")]
        assert len(logs) == 3
        if mode == "drop":
            assert not any(p.exists() for p in logs) and (Path(rows(out / "runs.csv")[0]["run_dir"]) / "run.json").is_file()
        else:
            for folder in logs:
                names = [p.name for p in folder.iterdir() if p.name.startswith("trace")]
                assert names and all(n.endswith(".json") for n in names)
        assert f"--logs {mode}" in (out / "study.md").read_text(encoding="utf-8")
