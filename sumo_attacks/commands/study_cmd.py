"""`sumo-attacks study NAME --out DIR`: one command per study in docs/ (its runs, tables and figures).

Each study is a module under `sumo_attacks/campaigns/` named in STUDIES; it exposes
`add_arguments(parser)` and `run(args) -> int`. The module is imported only when its study runs.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

from sumo_attacks.commands.options import path_arg

from sumo_attacks.campaigns.executors import DEFAULT_RUN_TIMEOUT_S

# study name -> (module under sumo_attacks.campaigns, one-line help)
STUDIES: dict[str, tuple[str, str]] = {
    "detection": ("study_detection", "the detectors' F1 per attack type beside VeReMi NextGen's, and the severity histogram (docs/beyond.md)"),
    "platoon": ("study_platoon", "CACC platoon: severity of each V2V attack by strength and attacker position, with and without fallback"),
}


def register(sub) -> None:
    p = sub.add_parser("study", help="run one of the studies of docs/ and write its tables and figures")
    studies = p.add_subparsers(dest="study", metavar="STUDY")
    studies.required = True
    for name, (module, help_text) in STUDIES.items():
        sp = studies.add_parser(name, help=help_text)
        sp.add_argument("--out", required=True, type=path_arg, metavar="DIR", help="output folder")
        sp.add_argument("--workers", type=int, default=2, metavar="N", help="worker processes (default: 2)")
        sp.add_argument("--run-timeout", type=float, default=DEFAULT_RUN_TIMEOUT_S, metavar="S",
                        help=f"stop a run after S seconds and report it as failed (default: {DEFAULT_RUN_TIMEOUT_S:g}; 0: no limit)")
        sp.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
        _module(module).add_arguments(sp)
        sp.set_defaults(handler=_handler(module))


def _module(name: str):
    return importlib.import_module(f"sumo_attacks.campaigns.{name}")


def _handler(module: str):
    def handle(args: argparse.Namespace) -> int:
        from sumo_attacks.core.errors import ConfigError

        if args.workers < 1:
            raise ConfigError("--workers", str(args.workers), "expected at least 1")
        return _module(module).run(args)
    return handle
