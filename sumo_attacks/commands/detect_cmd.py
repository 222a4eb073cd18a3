"""`sumo-attacks detect LOGS --out DIR`: the registered detectors over V2X message logs (VeReMi layout)."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_attacks.commands.options import path_arg


def register(sub) -> None:
    p = sub.add_parser("detect", help="score the detectors on message logs in the VeReMi Extension layout (docs/messages.md)")
    p.add_argument("logs", metavar="LOGS", nargs="+", type=Path,
                   help="a folder of traceJSON-*.json and traceGroundTruthJSON-*.json files (plain or .json.gz), or a run folder with messages/")
    p.add_argument("--out", required=True, type=path_arg, metavar="DIR", help="output folder (scores.csv)")
    p.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from sumo_attacks.run.message_log import SCORE_COLUMNS, SCORES_FILE, score_logs
    from sumo_attacks.run.outputs import csv_text, write_text_atomic

    rows = score_logs(args.logs)
    path = write_text_atomic(Path(args.out) / SCORES_FILE, csv_text(SCORE_COLUMNS, rows))
    print(f"{len(rows)} rows (attacker type x detector) in {path}")
    return 0
