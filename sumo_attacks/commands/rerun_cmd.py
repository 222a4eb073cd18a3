"""`sumo-attacks rerun DIR`: run a finished run again from its run.json and compare the outputs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sumo_attacks.commands.options import path_arg

#: exit code when the rerun finished but its outputs differ (2 stays "bad input")
EXIT_DIFFERENT = 1


def register(sub) -> None:
    p = sub.add_parser("rerun", help="rerun a finished run from its run.json and check the outputs are identical")
    p.add_argument("run_dir", metavar="DIR", type=Path, help="output folder of a finished run (holds run.json)")
    p.add_argument("--out", type=path_arg, metavar="DIR", help="fresh folder for the rerun (default: DIR.rerun)")
    p.add_argument("--backend", choices=("libsumo", "traci"), help="backend of the rerun (default: the run's)")
    p.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from sumo_attacks.run.rerun import rerun

    report = rerun(args.run_dir, args.out, args.backend)
    if report.version_changes:
        sys.stderr.write(f"sumo-attacks: note: package versions differ from the run's: {'; '.join(report.version_changes)}\n")
    if report.identical:
        print(f"identical: {', '.join(report.compared)} of {report.original} reproduced in {report.rerun}")
        return 0
    note = ""
    if report.sumo_version_then and report.sumo_version_then != report.sumo_version_now:
        note = f" (SUMO {report.sumo_version_then} then, {report.sumo_version_now} now)"
    sys.stderr.write(
        f"sumo-attacks: error: rerun of {report.original} differs in {', '.join(report.differing)}; "
        f"rerun outputs in {report.rerun}{note}\n"
    )
    return EXIT_DIFFERENT
