"""Benchmark sweeps: runs per second with 1 and 2 workers (speed-up) and peak memory per worker.

    python tools/bench_sweep.py [--runs 16] [--workers 1,2] [--executor local|dask] [--fcd keep|drop]

Each measurement is a fresh sweep of `--runs` paper-IV DPDA runs (full 120 s, distinct delays)
into a temporary folder, pool start-up included. Peak memory is each worker process's maximum
resident set size (getrusage ru_maxrss), read at the end of each of its runs.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from sumo_attacks.campaigns.results import read_run_json, runs_dir
from sumo_attacks.campaigns.sweep import parse_sweep, run_sweep


def bench(runs: int, workers: int, executor: str, fcd: str) -> dict:
    delays = [round(0.5 + 9.5 * i / max(1, runs - 1), 3) for i in range(runs)]
    sweep = parse_sweep(
        {"base": {"scenario": "paper-IV", "attack": "dpda"}, "grid": {"delay_s": delays}, "output": {"fcd": fcd}},
        "bench",
    )
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        outcome = run_sweep(sweep, Path(tmp) / "out", workers=workers, executor=executor, progress=False)
        peaks: dict[int, float] = {}
        cpu: dict[int, float] = {}
        for folder in runs_dir(Path(tmp) / "out").iterdir():
            block = (read_run_json(folder) or {}).get("sweep", {})
            pid, peak = block.get("worker_pid"), block.get("worker_peak_rss_mb")
            if pid is not None and peak is not None:
                peaks[pid] = max(peaks.get(pid, 0.0), float(peak))
                cpu[pid] = max(cpu.get(pid, 0.0), float(block.get("worker_cpu_s", 0.0)))
    return {
        "workers": workers,
        "runs": outcome.total,
        "failed": outcome.failed,
        "wall_s": round(outcome.wall_time_s, 2),
        "runs_per_s": round(outcome.total / outcome.wall_time_s, 3),
        "worker_processes": len(peaks),
        "peak_rss_mb_per_worker": sorted(round(v, 1) for v in peaks.values()),
        # CPU the workers got / (wall x workers): well below 1 means other processes took the cores
        "worker_cpu_share": round(sum(cpu.values()) / (outcome.wall_time_s * workers), 2),
        "cpu_s_per_run": round(sum(cpu.values()) / max(1, outcome.total), 3),
        "load_avg_1min_before": round(load_before, 2),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=16, help="runs per measurement (default 16)")
    p.add_argument("--workers", default="1,2", help="worker counts to measure, comma-separated (default 1,2)")
    p.add_argument("--executor", choices=("local", "dask"), default="local")
    p.add_argument("--fcd", choices=("keep", "gzip", "drop"), default="keep", help="what each run keeps of fcd.xml")
    args = p.parse_args(argv)
    counts = [int(w) for w in args.workers.split(",")]
    print(f"machine: {os.cpu_count()} CPUs; executor {args.executor}; {args.runs} runs of paper-IV dpda, 120 s, fcd {args.fcd}")
    results = [bench(args.runs, w, args.executor, args.fcd) for w in counts]
    for r in results:
        print(json.dumps(r))
    base = results[0]["runs_per_s"]
    for r in results[1:]:
        print(f"speed-up {r['workers']} vs {results[0]['workers']} workers: {r['runs_per_s'] / base:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
