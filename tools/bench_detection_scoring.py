#!/usr/bin/env python3
"""The detection study's scoring, timed again on a finished study folder (no run is repeated).

    sumo-attacks study detection --out DIR --workers 2
    python tools/bench_detection_scoring.py DIR [--workers 2] [--repeat 3]

Scores every group of DIR/runs.csv as the study does (reports/detection_study.py: f1_rows, its
groups on a process pool of --workers), into a temporary folder, and prints the wall time of each
repeat and whether the rows equal DIR/f1.csv. The study's own study.md gives the same phase of one
run ("s for the scoring and tables"); this one repeats it without the runs. No test depends on it.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def rows(path: Path) -> list[dict]:
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def main(argv=None) -> int:
    from sumo_attacks.campaigns.executors import mp_context
    from sumo_attacks.reports.detection_study import StudyRun, f1_rows
    from sumo_attacks.run.outputs import fmt

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("study", type=Path, metavar="DIR", help="a finished `sumo-attacks study detection --out DIR`")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--repeat", type=int, default=1)
    o = p.parse_args(argv)
    if not (o.study / "runs.csv").is_file():
        print(f"{o.study}: no runs.csv (not a detection study folder)", file=sys.stderr)
        return 2
    runs = [StudyRun(r["id"], r["network"], r["family"], r["attack"], r["family"], r["run_dir"], r["scenario"],
                     r["powertrain"], seed=int(r["seed"]) if r["seed"] else None, error=r["error"] or None,
                     compare=r["family"] != "truth-control") for r in rows(o.study / "runs.csv")]
    walls, same = [], True
    for _ in range(o.repeat):
        with tempfile.TemporaryDirectory(prefix="scoring-") as tmp:
            started = time.perf_counter()
            if o.workers > 1:
                with ProcessPoolExecutor(max_workers=o.workers, mp_context=mp_context()) as pool:
                    f1, _ = f1_rows(Path(tmp), runs, pool.map)
            else:
                f1, _ = f1_rows(Path(tmp), runs)
            walls.append(time.perf_counter() - started)
        table = rows(o.study / "f1.csv") if (o.study / "f1.csv").is_file() else None
        same = same and table is not None and [{k: fmt(v) for k, v in r.items()} for r in f1] == table
    print(f"{len(runs)} runs, {len(f1)} f1.csv rows, {o.workers} workers: scoring {statistics.median(walls):.1f} s wall "
          f"(median of {o.repeat}: {', '.join(f'{w:.1f}' for w in walls)}); rows equal to {o.study / 'f1.csv'}: {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
