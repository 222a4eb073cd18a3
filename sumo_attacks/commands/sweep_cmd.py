"""`sumo-attacks sweep SWEEP.toml --out DIR`: many runs in parallel, resumable, into results.parquet."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from sumo_attacks.commands.options import path_arg

from sumo_attacks.campaigns.executors import DEFAULT_RUN_TIMEOUT_S


def register(sub) -> None:
    p = sub.add_parser("sweep", help="run a parameter sweep (a SWEEP.toml, or a bundled study such as dpda-delay)")
    p.add_argument("sweep", metavar="SWEEP", help="a sweep file, or a bundled study: dpda-delay, penetration")
    p.add_argument("--out", required=True, type=path_arg, metavar="DIR", help="output folder: DIR/runs/<run_id>/, DIR/results.parquet")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="worker processes (default: the number of CPUs)")
    p.add_argument("--resume", action="store_true", help="continue a sweep in DIR: skip finished runs, rerun the others")
    p.add_argument("--executor", choices=("local", "dask"), default="local", help="local process pool (default) or Dask distributed")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 (with --executor dask)")
    p.add_argument("--run-timeout", type=float, default=DEFAULT_RUN_TIMEOUT_S, metavar="S",
                   help=f"stop a run after S seconds and record it as failed (default: {DEFAULT_RUN_TIMEOUT_S:g}; 0: no limit)")
    p.add_argument("--fcd", choices=("keep", "gzip", "drop"), default=None,
                   help="what each run folder keeps of its FCD; overrides the sweep file's [output] fcd")
    p.add_argument("--dry-run", action="store_true", help="check the sweep file and list its runs; run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from sumo_attacks.core.errors import ConfigError
    from sumo_attacks.campaigns.sweep import load_sweep, run_sweep

    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise ConfigError("--workers", str(workers), "expected a whole number >= 1")
    from sumo_attacks.campaigns.executors import check_timeout

    check_timeout(args.run_timeout)  # checked by --dry-run too (before: only once runs started)
    if args.scheduler and args.executor != "dask":
        raise ConfigError("--scheduler", args.scheduler, "needs --executor dask")
    sweep = load_sweep(args.sweep)
    if args.fcd is not None:
        import dataclasses

        sweep = dataclasses.replace(sweep, fcd=args.fcd)
    runs = sweep.runs()
    if args.dry_run:
        for run in runs:
            print(run.run_id)
        print(f"{sweep.name}: {len(runs)} runs; swept: {', '.join(sweep.swept) or 'nothing'}")
        return 0
    outcome = run_sweep(
        sweep,
        args.out,
        workers=workers,
        resume=args.resume,
        executor=args.executor,
        scheduler=args.scheduler,
        progress=not args.no_progress,
        runs=runs,
        run_timeout_s=args.run_timeout,
    )
    print(
        f"{sweep.name}: {outcome.total} runs ({outcome.ok} ok, {outcome.failed} failed, {outcome.skipped} already done) "
        f"in {outcome.wall_time_s:.1f} s; results in {outcome.results_path}"
    )
    refused = outcome.refused_input()
    if refused is not None:  # bad input that only SUMO could see: exit 2, as `run` says it
        raise ConfigError("", "", refused, text=refused)
    return 1 if outcome.failed else 0
