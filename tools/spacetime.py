#!/usr/bin/env python3
"""A space-time diagram of any SUMO FCD file: position along a path of edges against time, colour = speed.

    python tools/spacetime.py out/run/fcd.csv --out st.png
    python tools/spacetime.py fcd.xml --edges E1,E2,E3 --collisions collisions.xml --out st.png
    python tools/spacetime.py fcd.xml --route veh42 --window 60:90 --out st.png

The path is `--edges` (in driving order), else the route of `--route VEH`, else the route of the
FCD's first vehicle. Edge lengths are the largest position the FCD shows on each edge (to one step's
travel). A vehicle's points end at its first contact (`--collisions`: SUMO's --collision-output XML or
a run folder's collisions.csv; default: collisions.csv beside the FCD, if any). The FCD needs `pos`
and `lane` (SUMO's default FCD attributes have both). A thin wrapper around sumo_attacks.reports.spacetime.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.reports.spacetime import fcd_spacetime, plot_spacetime

PROG = "spacetime"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _window(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    start, colon, end = text.partition(":")
    try:
        a, b = float(start), float(end)
    except ValueError:
        raise ConfigError("--window", text, "expected START:END in seconds, e.g. 60:90") from None
    if not colon or not 0 <= a < b:
        raise ConfigError("--window", text, "expected START:END in seconds with 0 <= START < END")
    return a, b


def get_options(args: list[str] | None = None) -> argparse.Namespace:
    parser = _Parser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("fcd", type=Path, metavar="FCD", help="a SUMO FCD file: XML, CSV or Parquet (fcd.xml[.gz], fcd.csv[.gz], fcd.parquet)")
    parser.add_argument("--out", type=Path, required=True, metavar="PNG", help="the figure to write")
    path = parser.add_mutually_exclusive_group()
    path.add_argument("--edges", metavar="EDGE[,EDGE...]", help="the path, edges in driving order")
    path.add_argument("--route", metavar="VEH", help="the path: the edges this vehicle drives on")
    parser.add_argument("--collisions", type=Path, metavar="FILE",
                        help="collisions (SUMO XML or collisions.csv); default: collisions.csv beside FCD")
    parser.add_argument("--window", metavar="START:END", help="shade this attack window (s)")
    parser.add_argument("--title", default="", help="figure title")
    options = parser.parse_args(args)
    try:
        options.window_s = _window(options.window)
    except ConfigError as exc:
        parser.error(str(exc))
    options.edge_list = [e for e in options.edges.split(",") if e] if options.edges else None
    if options.edges is not None and not options.edge_list:
        parser.error("--edges: expected EDGE[,EDGE...]")
    if options.collisions is None and (options.fcd.parent / "collisions.csv").is_file():
        options.collisions = options.fcd.parent / "collisions.csv"
    return options


def main(options: argparse.Namespace) -> int:
    if not options.fcd.is_file():
        sys.stderr.write(f"{PROG}: error: FCD: no such file: {options.fcd}\n")
        return 2
    try:
        st = fcd_spacetime(options.fcd, options.edge_list, options.route, options.collisions)
    except ConfigError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    if not st.times:
        sys.stderr.write(f"{PROG}: error: {options.fcd}: no vehicle sample lies on the chosen path\n")
        return 2
    plot_spacetime([(options.fcd.name, st)], options.out, options.title, options.window_s)
    print(f"{options.out}: {len(st.times)} vehicles, {len(st.contacts)} with a contact, path {st.length_m:.1f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main(get_options()))
