#!/usr/bin/env python3
"""Run some of the reproduction's experiments in this one process, one after the other.

Each experiment goes through the reproduction's own task (devices and detection, the figures' FCD
where a figure draws it) into a temporary folder that is removed at the end. Made for profilers and
instruction counters, whose figures hold where wall times on a shared machine do not:

    python tools/run_experiments.py ba_IV_ev [dpda-6s_IV_ev ...] [--mitigated]
    valgrind --tool=callgrind --callgrind-out-file=/dev/null python tools/run_experiments.py ba_IV_ev

Prints each run's CPU time (time.process_time). No test depends on it.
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
    parser.add_argument("ids", nargs="+", help="experiment ids, <family>_<scenario>_<powertrain>: e.g. ba_IV_ev, baseline_I_ice")
    parser.add_argument("--mitigated", action="store_true", help="run each as its mitigated twin")
    args = parser.parse_args(argv)

    from sumo_attacks.campaigns.experiments import paper_experiments
    from sumo_attacks.campaigns.reproduce import reproduce_task, run_job

    known = {e.id: e for e in paper_experiments()}
    unknown = [i for i in args.ids if i not in known]
    if unknown:
        families = sorted({e.family.key for e in known.values()})
        print(f"run_experiments: unknown experiment id(s) {', '.join(unknown)}: expected <family>_<scenario>_<powertrain>, "
              f"family one of {', '.join(families)}", file=sys.stderr)
        return 2
    out = Path(tempfile.mkdtemp(prefix="run-experiments-"))
    try:
        for experiment_id in args.ids:
            cpu = time.process_time()
            record = run_job(reproduce_task(known[experiment_id], out, mitigate=args.mitigated))
            status = f"failed: {record.error}" if record.error else "ok"
            print(f"{experiment_id}: {time.process_time() - cpu:.3f} s CPU, {status}")
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
