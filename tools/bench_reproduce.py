#!/usr/bin/env python3
"""Wall time of the whole `sumo-attacks reproduce` on this machine (target: under 60 s on 2 cores).

    python tools/bench_reproduce.py [--workers 2] [--out DIR] [--keep]

Runs the installed command as a fresh process (Python start-up, the worker pool, every run, the
figures and the report all included) and prints its wall time, then where the time went: the
runs' own wall times from their run.json, and one FCD read and one figure timed in-process.
The load average before the run and the workers' CPU time (from DIR/reproduce.json) are printed
too: on a shared machine the wall time grows with the other load, the CPU time hardly does.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def command() -> list[str]:
    exe = Path(sys.executable).with_name("sumo-attacks")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "sumo_attacks"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: the usable cores)")
    parser.add_argument("--out", type=Path, help="output folder (default: a temporary one, removed afterwards)")
    parser.add_argument("--keep", action="store_true", help="keep the temporary output folder")
    args = parser.parse_args(argv)

    out = args.out or Path(tempfile.mkdtemp(prefix="bench-reproduce-"))
    if args.out and out.exists():
        shutil.rmtree(out)
    cmd = command() + ["reproduce", "--out", str(out), "--no-progress"]
    if args.workers:
        cmd += ["--workers", str(args.workers)]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    started = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        print(f"reproduce failed (exit {proc.returncode}) after {wall:.1f} s")
        return 1
    runs = sorted((out / "runs").glob("*/run.json"))
    timing = json.loads((out / "reproduce.json").read_text())
    run_walls = [r["wall_s"] for r in timing["runs"].values()]
    run_cpu = sum(r["cpu_s"] for r in timing["runs"].values())
    fig_cpu = sum(f["cpu_s"] for f in timing["figures"].values())
    mit = timing.get("mitigated", {})  # the mitigated twins (docs/beyond.md)
    run_cpu += sum(r["cpu_s"] for r in mit.values())
    if args.workers:
        workers = args.workers
    else:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)

    from sumo_attacks.sumo.fcd import iter_fcd
    from sumo_attacks.reports.figures import figure_jobs, plot_figure

    t0 = time.perf_counter()
    n = sum(1 for _ in iter_fcd(runs[0].parent / "fcd.xml"))
    fcd_s = time.perf_counter() - t0
    job = figure_jobs(out)[0]
    scratch = Path(tempfile.mkdtemp(prefix="bench-fig-"))
    t0 = time.perf_counter()
    plot_figure(job[0], job[1], scratch / "f.png", job[3])
    fig_s = time.perf_counter() - t0
    shutil.rmtree(scratch, ignore_errors=True)
    n_figs = len(list((out / "figures").glob("*.png")))

    print(f"command: {' '.join(cmd)}")
    print(f"load average before: {load:.2f} on {os.cpu_count()} cores, {workers} workers")
    print(f"reproduce wall time: {wall:.1f} s  ({proc.stdout.strip()})")
    print(f"CPU time in the workers: runs {run_cpu:.1f} s + figures {fig_cpu:.1f} s = {run_cpu + fig_cpu:.1f} s, "
          f"{(run_cpu + fig_cpu) / workers:.1f} s per worker (about the wall time on an otherwise idle machine, "
          f"plus start-up)")
    print(f"mitigated twins: {len(mit)} (their CPU time is in the runs' figure above)")
    print(f"runs: {len(run_walls)}, per run {statistics.median(run_walls):.2f} s median, "
          f"{max(run_walls):.2f} s max, {sum(run_walls):.1f} s summed ({sum(run_walls) / workers:.1f} s per worker)")
    print(f"one FCD read ({n} samples): {fcd_s:.2f} s; one 2x2 figure (two FCD reads + drawing): {fig_s:.2f} s; "
          f"{n_figs} figures")
    if args.out is None and not args.keep:
        shutil.rmtree(out, ignore_errors=True)
    else:
        print(f"outputs kept in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
