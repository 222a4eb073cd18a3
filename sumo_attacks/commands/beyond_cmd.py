"""`sumo-attacks beyond --out DIR`: the paper's runs and the V2X attacks with SSM, energy, detection and mitigation."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_attacks.commands.options import path_arg

from sumo_attacks.campaigns.executors import DEFAULT_RUN_TIMEOUT_S


def register(sub) -> None:
    p = sub.add_parser("beyond", help="runs with SUMO's SSM/emission devices, detectors and mitigation; write beyond.md, CSVs and a figure")
    p.add_argument("--out", required=True, type=path_arg, metavar="DIR", help="output folder (runs/, mitigated/, figures/, beyond.md, *.csv)")
    p.add_argument("--workers", type=int, default=2, metavar="N", help="worker processes (default: 2)")
    p.add_argument("--only", metavar="FAMILY[,FAMILY...]", help="only these families, e.g. baseline,ba,eventual-stop (default: all)")
    p.add_argument("--scenarios", metavar="S[,S...]", default="I,II,III,IV", help="paper scenarios (default: I,II,III,IV)")
    p.add_argument("--no-mitigation", action="store_true", help="skip the mitigated twins")
    p.add_argument("--run-timeout", type=float, default=DEFAULT_RUN_TIMEOUT_S, metavar="S",
                   help=f"stop a run after S seconds and report it as failed (default: {DEFAULT_RUN_TIMEOUT_S:g}; 0: no limit)")
    p.add_argument("--fcd", choices=("keep", "gzip", "drop"), default="gzip",
                   help="what the run folders keep of their FCD (default gzip: fcd.csv.gz, written by SUMO)")
    p.add_argument("--report-only", action="store_true", help="only (re)write the report from the runs in DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from sumo_attacks.campaigns.experiments import SCENARIOS, beyond_experiments, beyond_families
    from sumo_attacks.campaigns.reproduce import run_beyond
    from sumo_attacks.core.errors import ConfigError
    from sumo_attacks.reports.beyond_report import write_beyond_report
    from sumo_attacks.run.outputs import prepare_out_dir

    if args.workers < 1:
        raise ConfigError("--workers", str(args.workers), "expected at least 1")
    known = {f.key for f in beyond_families()}
    families = None
    if args.only is not None:
        families = [k.strip() for k in args.only.split(",") if k.strip()]
        if not families:
            raise ConfigError("--only", repr(args.only), "expected one or more families, comma-separated")
        for k in families:
            if k not in known:
                raise ConfigError("--only", k, f"unknown family (known: {', '.join(sorted(known))})")
    scenarios = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    for s in scenarios:
        if s not in SCENARIOS:
            raise ConfigError("--scenarios", s, f"expected one of {', '.join(SCENARIOS)}")
    failed = []
    if args.report_only and not Path(args.out).is_dir():
        raise ConfigError("--out", str(args.out), "no such folder: nothing to report on (--report-only)")
    if args.report_only and not (Path(args.out) / "runs").is_dir():  # before: an empty report, exit 0
        raise ConfigError("--out", str(args.out), "holds no runs/ folder of a beyond campaign: nothing to report on (--report-only)")
    if not args.report_only:
        prepare_out_dir(args.out)  # an --out that cannot be made is said before any run
        records = run_beyond(args.out, beyond_experiments(families, scenarios), workers=args.workers,
                             mitigation=not args.no_mitigation, progress=not args.no_progress,
                             run_timeout_s=args.run_timeout, fcd=args.fcd)
        failed = [r for r in records if r.error]
        for r in failed:
            print(f"failed: {'mitigated/' if r.mitigated else ''}{r.id}: {r.error}")
    written = write_beyond_report(args.out)
    print(f"report in {written['report']}")
    return 1 if failed else 0
