#!/usr/bin/env python3
"""Where the reproduction's CPU goes: SUMO's own part against the plug-in's (issue 12, item 2).

Runs every task of `sumo-attacks reproduce` (the 96 runs, their mitigated twins, the 9 figure
jobs) one after the other in this process, and splits the CPU time: SUMO's own libsumo calls
(start, the steps without the step listeners, close: the SSM device writes its trajectories and
SUMO closes its FCD there), the rest of the runs (the plug-in: control, observers, measuring,
publishing), and the figures. SUMO's part plus the figures, halved, is the floor of
`reproduce --workers 2` on two cores however fast the plug-in's own code becomes.

    python tools/bench_reproduce_split.py [--out DIR]

CPU time (time.process_time), so other load on a shared machine matters less; no test depends on it.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="work folder (default: a temporary one, removed at the end)")
    args = parser.parse_args(argv)

    import libsumo

    spent = {"start": 0.0, "steps": 0.0, "close": 0.0}

    def timed(fn, key):
        def call(*a, **k):
            t = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[key] += time.process_time() - t
        return call

    # libsumo's simulationStep calls the SWIG step it saved as _libsumo_step, then the step listeners
    libsumo._libsumo_step = timed(libsumo._libsumo_step, "steps")
    libsumo.simulation.start = timed(libsumo.simulation.start, "start")
    libsumo.simulation.close = timed(libsumo.simulation.close, "close")

    from sumo_attacks.campaigns.experiments import paper_experiments
    from sumo_attacks.campaigns.reproduce import reproduce_task, run_job, wants_mitigation
    from sumo_attacks.reports import figures as figs

    out = args.out or Path(tempfile.mkdtemp(prefix="bench-split-"))
    try:
        runs = twins = 0
        started = time.process_time()
        for experiment in paper_experiments():
            record = run_job(reproduce_task(experiment, out))
            runs += 1
            if record.error:
                print(f"{experiment.id} failed: {record.error}", file=sys.stderr)
            elif wants_mitigation(experiment, record, "collided"):
                run_job(reproduce_task(experiment, out, mitigate=True))
                twins += 1
        runs_cpu = time.process_time() - started
        started = time.process_time()
        jobs = figs.figure_jobs(out)
        for job in jobs:
            figs.plot_job(job)
        figures_cpu = time.process_time() - started
    finally:
        if args.out is None:
            shutil.rmtree(out, ignore_errors=True)
    sumo = sum(spent.values())
    floor = (sumo + figures_cpu) / 2
    print("| what | CPU s (`python tools/bench_reproduce_split.py`) |")
    print("| --- | --- |")
    print(f"| {runs} runs and {twins} mitigated twins, in all | {runs_cpu:.1f} |")
    print(f"| of which SUMO's own libsumo calls (start {spent['start']:.1f}, steps {spent['steps']:.1f}, close {spent['close']:.1f}) | {sumo:.1f} |")
    print(f"| of which the plug-in (control, observers, measuring, publishing) | {runs_cpu - sumo:.1f} |")
    print(f"| the {len(jobs)} figure jobs (matplotlib) | {figures_cpu:.1f} |")
    print(f"| floor of `reproduce --workers 2` (SUMO's part and the figures, on two cores) | {floor:.1f} s wall |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
