"""`sumo-attacks reproduce --out DIR [--workers N]`: every experiment of the paper, its tables and figures."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_attacks.campaigns.executors import DEFAULT_RUN_TIMEOUT_S


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="run every experiment of the paper in parallel; write report.md, CSVs and figures")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder (runs/, figures/, report.md, *.csv)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: the usable cores)")
    p.add_argument("--only", metavar="FAMILY[,FAMILY...]",
                   help="run only these experiment families, e.g. baseline,ba (default: all)")
    p.add_argument("--mitigation", choices=("collided", "all", "off"), default="collided",
                   help="run the six attacks of the paper's tables again with the mitigation: where they collided "
                        "(default), always, or never (docs/beyond.md)")
    p.add_argument("--run-timeout", type=float, default=DEFAULT_RUN_TIMEOUT_S, metavar="S",
                   help=f"stop a run after S seconds and report it as failed (default: {DEFAULT_RUN_TIMEOUT_S:g}; 0: no limit)")
    p.add_argument("--fcd", choices=("auto", "keep", "gzip", "drop"), default="auto",
                   help="what the run folders keep of their FCD: auto (default: gzipped fcd.csv.gz for the runs a figure "
                        "draws, none elsewhere; about 15 MB in all), keep, gzip or drop for every run")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from sumo_attacks.core.errors import ConfigError
    from sumo_attacks.campaigns.experiments import family, paper_experiments, select
    from sumo_attacks.campaigns.reproduce import reproduce

    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", str(args.workers), "expected at least 1")
    experiments = paper_experiments()
    if args.only:
        keys = [k.strip() for k in args.only.split(",") if k.strip()]
        for k in keys:
            try:
                family(k)
            except ConfigError as exc:
                raise ConfigError("--only", k, exc.problem) from None
        experiments = select(experiments, keys)
    result = reproduce(args.out, workers=args.workers, experiments=experiments,
                       figures=not args.no_figures, progress=not args.no_progress, mitigation=args.mitigation,
                       run_timeout_s=args.run_timeout, fcd=args.fcd)
    failed = result.failed
    failed = failed + [r for r in result.mitigated if r.error]
    print(f"{len(result.records)} runs and {len(result.mitigated)} mitigated ({len(failed)} failed), {len(result.figures)} figures, "
          f"{result.wall_time_s:.1f} s; report in {result.report}")
    for r in failed:
        print(f"failed: {r.id}: {r.error}")
    return 1 if failed else 0
