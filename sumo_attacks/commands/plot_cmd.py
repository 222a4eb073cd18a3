"""`sumo-attacks plot RESULTS --kind heatmap|curve|onset --out FILE.png`: figures from results.parquet."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_attacks.commands.options import path_arg, prepare_parent


def register(sub) -> None:
    from sumo_attacks.reports.plots import KINDS

    p = sub.add_parser("plot", help="plot a sweep's results.parquet (heatmap, curve with 95 %% intervals, collision onset)")
    p.add_argument("results", type=path_arg, metavar="RESULTS", help="a results.parquet, or the sweep's output folder")
    p.add_argument("--kind", choices=KINDS, required=True, help="heatmap: value over x and y; curve: value against x; onset: smallest x with a collision")
    p.add_argument("--out", required=True, type=path_arg, metavar="FILE.png", help="the PNG to write")
    p.add_argument("--x", metavar="COLUMN", help="x axis (default: the first numeric swept column)")
    p.add_argument("--y", action="append", metavar="COLUMN", default=None, help="heatmap rows / curve and onset groups (repeatable; default: the other swept columns)")
    p.add_argument("--value", default="collided", metavar="COLUMN", help="what to show (default: collided, as a probability)")
    p.add_argument("--facet", metavar="COLUMN", help="curve: one panel per value of this column (e.g. attack)")
    p.add_argument("--where", action="append", default=[], metavar="KEY=VALUE", help="keep only the runs whose column KEY holds VALUE: a number, true/false or text (repeatable)")
    p.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from sumo_attacks.reports import plots
    from sumo_attacks.core.errors import ConfigError
    from sumo_attacks.campaigns.results import read_results

    if args.out.is_dir() or args.out.suffix.lower() != ".png":
        raise ConfigError("--out", str(args.out), "expected the path of a .png file to write")
    prepare_parent(args.out, "--out")
    frame, meta = read_results(args.results)
    frame = plots.filter_rows(frame, args.where)
    axes = plots.default_axes(frame, meta)
    x = args.x or axes["x"]
    if x is None:
        raise ConfigError("--x", "", "no numeric swept column to put on the x axis: name one with --x")
    groups = args.y if args.y is not None else [g for g in axes["groups"] if g not in (x, args.facet)]
    if args.facet is not None and args.kind != "curve":  # before: silently ignored
        raise ConfigError("--facet", args.facet, f"only with --kind curve (a {args.kind} has one panel)")
    for name, column in (("--y", g) for g in groups):
        if column == x:
            raise ConfigError(name, column, "is the x axis too (--x): give another column")
    if args.facet is not None and (args.facet == x or args.facet in groups):
        raise ConfigError("--facet", args.facet, "is already an axis (--x or --y): give another column")
    plots.check_value(frame, args.value, str(args.results))
    source = str(args.results)
    if args.kind == "heatmap":
        out = plots.plot_heatmap(frame, x, groups, args.value, args.out, source)
    elif args.kind == "curve":
        out = plots.plot_curve(frame, x, args.value, args.out, groups, args.facet, source)
        table = plots.aggregate(frame, [*([args.facet] if args.facet else []), *groups, x], args.value)
        print(table.to_string(index=False))
    else:
        out = plots.plot_onset(frame, x, groups, args.out, args.value, source)
        print(plots.collision_onset(frame, x, groups, args.value).to_string(index=False))
    print(f"wrote {out}")
    return 0
