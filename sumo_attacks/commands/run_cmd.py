"""`sumo-attacks run SCENARIO ...`: one simulation, its outputs in --out."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_attacks.commands.options import parse_ring_targets, parse_sets, parse_window


def register(sub) -> None:
    p = sub.add_parser("run", help="run one scenario (a bundled name such as paper-IV, or a .toml file)")
    p.add_argument("scenario", metavar="SCENARIO", help="paper-I .. paper-IV, or a path to a scenario file")
    p.add_argument("--powertrain", choices=("ev", "ice"), help="powertrain of the ACC vehicles (default: the file's)")
    p.add_argument("--attack", metavar="NAME", help="attack to inject (see `sumo-attacks attacks`); default: the file's")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", dest="sets", default=[],
                   help="attack parameter by bare name (delay_s=6) or scenario field (simulation.seed=3); repeatable")
    p.add_argument("--targets", metavar="SPEC", help="attacked vehicles, e.g. ids:1,5,6")
    p.add_argument("--window", metavar="START:END", help="attack window in seconds, e.g. 60:90")
    p.add_argument("--seed", type=int, metavar="N", help="SUMO's random seed")
    p.add_argument("--backend", choices=("libsumo", "traci"), default="libsumo", help="how to talk to SUMO")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.set_defaults(handler=handle)


def overrides_from(args: argparse.Namespace) -> dict:
    overrides = parse_sets(args.sets)
    if args.powertrain:
        overrides["fleet.powertrain"] = args.powertrain
    if args.attack:
        overrides["attack.name"] = args.attack
    if args.targets:
        overrides["attack.targets"] = parse_ring_targets(args.targets)
    if args.window:
        overrides["attack.window_s"] = parse_window(args.window)
    if args.seed is not None:
        overrides["simulation.seed"] = args.seed
    return overrides


def handle(args: argparse.Namespace) -> int:
    from sumo_attacks.config import load_scenario
    from sumo_attacks.runner import run_scenario

    scenario = load_scenario(args.scenario, overrides_from(args))
    result = run_scenario(scenario, args.out, backend=args.backend)
    first = "none" if result.first_collision_s is None else f"{result.first_collision_s:.3f} s"
    print(f"{scenario.name} [{scenario.fleet.powertrain}, attack {scenario.attack.name}]: "
          f"first collision {first}; outputs in {result.out_dir}")
    return 0
