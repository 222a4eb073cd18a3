#!/usr/bin/env python3
"""The paper's per-phase metrics of any SUMO FCD file, printed as metrics.csv (streamed, not loaded).

    python tools/fcd_metrics.py out/fcd.csv --phases pre=30:60,during=60:90,post=90:120

The FCD is SUMO's CSV (fcd.csv, fcd.csv.gz: read vectorised), its Parquet (fcd.parquet, as
`reproduce` keeps for its figure runs: read the same way) or XML (fcd.xml, fcd.xml.gz: streamed).
It needs `speed`, `leaderID` and `leaderGap` (SUMO writes the leader attributes with
--fcd-output.max-leader-distance); a file without them exits 2 naming the attribute. Persons and
containers in the FCD are not counted. A thin wrapper around sumo_attacks.run.fcd_metrics.phase_metrics
(docs/outputs.md).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from sumo_attacks.core.schedule import Phase
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run.fcd_metrics import phase_metrics
from sumo_attacks.run.outputs import metrics_csv

PROG = "fcd_metrics"
DEFAULT_PHASES = "pre=30:60,during=60:90,post=90:120"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def parse_phases(text: str) -> tuple[Phase, ...]:
    """'pre=30:60,during=60:90' -> phases; ConfigError naming --phases on bad input."""
    phases = []
    for item in text.split(","):
        name, sep, span = item.strip().partition("=")
        start, colon, end = span.partition(":")
        try:
            start_s, end_s = float(start), float(end)
        except ValueError:
            raise ConfigError("--phases", item, "expected NAME=START:END in seconds, e.g. pre=30:60") from None
        if not (sep and colon and name) or not (math.isfinite(start_s) and math.isfinite(end_s)):
            raise ConfigError("--phases", item, "expected NAME=START:END in seconds, e.g. pre=30:60")
        if not 0 <= start_s < end_s:
            raise ConfigError("--phases", item, "expected 0 <= START < END")
        if name in (p.name for p in phases):
            raise ConfigError("--phases", item, f"phase {name!r} is given twice")
        phases.append(Phase(name, start_s, end_s))
    return tuple(phases)


def get_options(args: list[str] | None = None) -> argparse.Namespace:
    parser = _Parser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("fcd", type=Path, metavar="FCD", help="a SUMO FCD file: CSV (.csv, .csv.gz), Parquet (.parquet) or XML (.xml, .xml.gz)")
    parser.add_argument("--phases", default=DEFAULT_PHASES, metavar="NAME=START:END[,...]",
                        help=f"phases in seconds, half-open [START, END) (default {DEFAULT_PHASES})")
    parser.add_argument("--vehicles", metavar="ID[,ID...]", help="only these vehicle ids (default: all)")
    parser.add_argument("--first-collision-s", type=float, metavar="S",
                        help="first collision time; a phase ending after it is marked valid=false")
    options = parser.parse_args(args)
    try:
        options.phase_list = parse_phases(options.phases)
    except ConfigError as exc:
        parser.error(str(exc))
    options.vehicle_list = [v for v in options.vehicles.split(",") if v] if options.vehicles else None
    if options.vehicles is not None and not options.vehicle_list:
        parser.error("--vehicles: expected ID[,ID...]")
    if options.first_collision_s is not None and not math.isfinite(options.first_collision_s):
        parser.error("--first-collision-s: expected a finite number of seconds")
    return options


def main(options: argparse.Namespace) -> int:
    try:
        metrics = phase_metrics(
            options.fcd, options.phase_list, vehicles=options.vehicle_list,
            first_collision_s=options.first_collision_s,
        )
        if options.vehicle_list and not any(m.vehicles for m in metrics):
            raise ConfigError("--vehicles", options.vehicles, f"no vehicle of these is in {options.fcd} within the phases")
    except ConfigError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    sys.stdout.write(metrics_csv(metrics))
    return 0


if __name__ == "__main__":
    sys.exit(main(get_options()))
