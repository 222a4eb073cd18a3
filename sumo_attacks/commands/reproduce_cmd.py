"""`sumo-attacks reproduce --out DIR [--workers N]`: every experiment of the paper, its tables and figures."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_attacks.commands.options import path_arg

from sumo_attacks.campaigns.executors import DEFAULT_RUN_TIMEOUT_S


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="run every experiment of the paper in parallel; write report.md, CSVs and figures")
    p.add_argument("--out", required=True, type=path_arg, metavar="DIR", help="output folder (runs/, figures/, report.md, *.csv)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: the usable cores)")
    p.add_argument("--only", metavar="FAMILY[,FAMILY...]",
                   help="run only these experiment families, e.g. baseline,ba (default: all)")
    p.add_argument("--mitigation", choices=("collided", "all", "off"), default="collided",
                   help="run the six attacks of the paper's tables again with the mitigation: where they collided "
                        "(default), always, or never (docs/beyond.md)")
    p.add_argument("--run-timeout", type=float, default=DEFAULT_RUN_TIMEOUT_S, metavar="S",
                   help=f"stop a run after S seconds and report it as failed (default: {DEFAULT_RUN_TIMEOUT_S:g}; 0: no limit)")
    p.add_argument("--robustness", nargs="?", const="all", metavar="NAME[,NAME...]",
                   help="then rerun the paper's runs under small perturbations (idm+5%%, idm-5%%, step-0.1s, onset-0.5s, "
                        "onset+0.5s; default: all) and add a `robust` column to claims.csv (sumo_attacks/campaigns/robustness.py)")
    p.add_argument("--fcd", choices=("auto", "keep", "gzip", "drop"), default="auto",
                   help="what the run folders keep of their FCD: auto (default: SUMO's fcd.parquet with the attributes "
                        "the figures read for the runs a figure draws, none elsewhere; about 20 MB in all), or keep, gzip "
                        "(the full FCD) or drop for every run")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--fit", action="store_true",
                   help="also search, per attack, the reading that reproduces the paper's table best: DIR/fit.csv and a "
                        "report section (about 40 short runs; sumo_attacks/campaigns/fit.py)")
    p.add_argument("--report-only", action="store_true",
                   help="no simulation: write report.md and the CSVs again from the runs and figures already in DIR")
    p.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from sumo_attacks.core.errors import ConfigError
    from sumo_attacks.campaigns.experiments import family, paper_experiments, select
    from sumo_attacks.campaigns.reproduce import reproduce
    from sumo_attacks.run.outputs import prepare_out_dir

    if args.report_only:
        from sumo_attacks.campaigns.reproduce import rewrite_report

        if args.fit:
            _fit(args)
        print(f"report in {rewrite_report(args.out)}")
        return 0
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", str(args.workers), "expected at least 1")
    experiments = paper_experiments()
    if args.only is not None:
        keys = [k.strip() for k in args.only.split(",") if k.strip()]
        if not keys:
            raise ConfigError("--only", repr(args.only), "expected one or more families, comma-separated")
        for k in keys:
            try:
                family(k)
            except ConfigError as exc:
                raise ConfigError("--only", k, exc.problem) from None
        experiments = select(experiments, keys)
    perturbations = _perturbations(args.robustness) if args.robustness else ()
    if perturbations and not any(e.family.paper for e in experiments):
        raise ConfigError("--robustness", args.only or "", "needs at least one of the paper's own families (--only)")
    prepare_out_dir(args.out)  # an --out that cannot be made is said before any run
    result = reproduce(args.out, workers=args.workers, experiments=experiments,
                       figures=not args.no_figures, progress=not args.no_progress, mitigation=args.mitigation,
                       run_timeout_s=args.run_timeout, fcd=args.fcd)
    failed = result.failed
    failed = failed + [r for r in result.mitigated if r.error]
    print(f"{len(result.records)} runs and {len(result.mitigated)} mitigated ({len(failed)} failed), {len(result.figures)} figures, "
          f"{result.wall_time_s:.1f} s; report in {result.report}")
    for r in failed:
        print(f"failed: {r.id}: {r.error}")
    if args.fit:
        from sumo_attacks.campaigns.reproduce import rewrite_report

        _fit(args)
        rewrite_report(args.out, experiments)
    if perturbations:
        from sumo_attacks.campaigns.reproduce import default_workers
        from sumo_attacks.campaigns.robustness import check_robustness, write_robustness

        rob = check_robustness(args.out, experiments, perturbations=perturbations, workers=args.workers or default_workers(),
                               run_timeout_s=args.run_timeout)
        written = write_robustness(args.out, rob)
        judged = [c for c in rob.claims if c.survives is not None]
        print(f"robustness: {sum(bool(c.survives) for c in judged)} of {len(judged)} claims keep their verdict under "
              f"{len(rob.perturbations)} perturbations ({len(rob.records)} runs, {len(rob.failed)} failed, {rob.wall_time_s:.1f} s); "
              f"{written['robustness']}")
        for r in rob.failed:
            print(f"failed: {r.perturbation}/{r.id}: {r.error}")
        failed = failed + rob.failed
    return 1 if failed else 0


def _fit(args: argparse.Namespace) -> None:
    from sumo_attacks.campaigns.fit import run_fit

    if args.workers is not None and args.workers < 1:
        from sumo_attacks.core.errors import ConfigError

        raise ConfigError("--workers", str(args.workers), "expected at least 1")
    rows = run_fit(args.out, workers=args.workers or 2, run_timeout_s=args.run_timeout)
    best = ", ".join(f"{r['attack']}: {r['params']} ({r['residual']})" for r in rows if r["best"] == "yes")
    print(f"fit: {len(rows)} readings; best: {best}; in {args.out / 'fit.csv'}")



def _perturbations(text: str):
    from sumo_attacks.campaigns.robustness import PERTURBATIONS, perturbation

    if text == "all":
        return PERTURBATIONS
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names or len(set(names)) != len(names):
        from sumo_attacks.core.errors import ConfigError

        raise ConfigError("--robustness", text, "expected perturbation names, each once, e.g. idm+5%,onset+0.5s")
    return tuple(perturbation(n) for n in names)
