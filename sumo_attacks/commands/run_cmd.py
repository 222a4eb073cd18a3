"""`sumo-attacks run SCENARIO ...` or `sumo-attacks run --sumocfg FILE ... [-- SUMO_OPTIONS]`: one
simulation, its outputs in --out. With --sumocfg the user's own SUMO configuration runs unchanged
(docs/porting.md); everything after a bare `--` is passed to SUMO."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from sumo_attacks.commands.options import parse_ring_targets, parse_sets, parse_window
from sumo_attacks.core.errors import ConfigError


def register(sub) -> None:
    p = sub.add_parser("run", help="run one scenario (a bundled name such as paper-IV, or a .toml file) or your own .sumocfg",
                       epilog="Options after a bare `--` go to SUMO unchanged (with --sumocfg), e.g. `-- --end 600`.")
    p.add_argument("scenario", metavar="SCENARIO", nargs="?", help="paper-I .. paper-IV, or a path to a scenario file (omit with --sumocfg)")
    p.add_argument("--sumocfg", type=Path, metavar="FILE", help="run your own SUMO configuration instead of a scenario")
    p.add_argument("--powertrain", choices=("ev", "ice"), help="powertrain of the ACC vehicles (default: the file's)")
    p.add_argument("--attack", metavar="NAME", help="attack to inject (see `sumo-attacks attacks`); default: the file's")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", dest="sets", default=[],
                   help="attack parameter by bare name (delay_s=6) or scenario field (simulation.seed=3); repeatable")
    p.add_argument("--targets", metavar="SPEC",
                   help="attacked vehicles: ids:1,5,6 (ring); with --sumocfg also type:TYPEID, fraction:0.05, fraction:0.1,type:T")
    p.add_argument("--window", metavar="START:END[,START:END]", help="attack window(s) in seconds, e.g. 60:90 or 60:90,120:150")
    p.add_argument("--intermittent", metavar="ON:PERIOD", help="(--sumocfg) on for ON s at the start of every PERIOD s within --window")
    p.add_argument("--random-onset", metavar="DURATION", help="(--sumocfg) one DURATION s window at a seeded random start within --window")
    p.add_argument("--no-fcd", action="store_true", help="(--sumocfg) write no FCD (and no metrics.csv): fastest")
    p.add_argument("--fcd-scope", choices=("all", "attacked"), default="all",
                   help="(--sumocfg) FCD of all vehicles, or of the targeted ones only (see --fcd-radius)")
    p.add_argument("--fcd-radius", type=float, default=0.0, metavar="M",
                   help="(--sumocfg, --fcd-scope attacked) also record every vehicle within M m of a targeted one")
    p.add_argument("--lookahead", type=float, default=1000.0, metavar="M", help="(--sumocfg) leader search distance in m")
    p.add_argument("--devices", action="store_true",
                   help="(ring) SUMO's SSM device on the attacked vehicles and its energy models: min TTC, max DRAC and "
                        "kWh/100 km or l/100 km columns in metrics.csv, energy.csv (docs/beyond.md)")
    p.add_argument("--detect", action="store_true",
                   help="(ring) run the detectors (consistency, plausibility, residual) on the ACC vehicles: "
                        "detection.csv, detection_summary.csv")
    p.add_argument("--mitigate", action="store_true",
                   help="(ring) fall back to a sensor-only IDM while the consistency detector alarms (implies --detect): "
                        "mitigation.csv")
    p.add_argument("--gui", action="store_true", help="watch the run in sumo-gui (implies --backend traci)")
    p.add_argument("--seed", type=int, metavar="N", help="SUMO's random seed")
    p.add_argument("--backend", choices=("libsumo", "traci"), default="libsumo", help="how to talk to SUMO")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.set_defaults(handler=handle, accepts_sumo_args=True)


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
    from sumo_attacks.run.scenario import load_scenario
    from sumo_attacks.run.runner import run_scenario

    if args.sumocfg is not None:
        return handle_sumocfg(args)
    if args.scenario is None:
        raise ConfigError("run", "SCENARIO", "give a scenario (paper-I .. paper-IV or a .toml file) or --sumocfg FILE")
    for flag, used in (("--intermittent", args.intermittent), ("--random-onset", args.random_onset), ("--no-fcd", args.no_fcd),
                       ("--fcd-scope", args.fcd_scope != "all"), ("--fcd-radius", args.fcd_radius != 0.0), ("--", bool(getattr(args, "sumo_args", None)))):
        if used:
            raise ConfigError(flag, "", "only with --sumocfg (the ring scenarios take their settings from the scenario file)")
    backend = "traci" if args.gui else args.backend
    scenario = load_scenario(args.scenario, overrides_from(args))
    extra, devices = beyond_from(args, scenario)
    result = run_scenario(scenario, args.out, backend=backend, gui=args.gui, extra_controllers=extra, devices=devices)
    first = "none" if result.first_collision_s is None else f"{result.first_collision_s:.3f} s"
    print(f"{scenario.name} [{scenario.fleet.powertrain}, attack {scenario.attack.name}]: "
          f"first collision {first}; outputs in {result.out_dir}")
    return 0


def beyond_from(args: argparse.Namespace, scenario) -> tuple[list, object]:
    """(extra controllers, Devices or None) of --detect / --mitigate / --devices (docs/beyond.md)."""
    extra: list = []
    if getattr(args, "mitigate", False):
        from sumo_attacks.run.mitigation import mitigation_for

        extra = [mitigation_for(scenario)]
    elif getattr(args, "detect", False):
        from sumo_attacks.run.detection import detection_observer

        extra = [detection_observer(scenario)]
    devices = None
    if getattr(args, "devices", False):
        from sumo_attacks.run.devices import Devices

        devices = Devices()
    return extra, devices


def handle_sumocfg(args: argparse.Namespace) -> int:
    from sumo_attacks.core.schedule import parse_schedule
    from sumo_attacks.run.sumocfg_runner import run_sumocfg
    from sumo_attacks.core.targets import parse_targets

    if args.scenario is not None:
        raise ConfigError("run", args.scenario, "give either SCENARIO or --sumocfg FILE, not both")
    if not args.sumocfg.is_file():
        raise ConfigError(str(args.sumocfg), "", "sumocfg file not found")
    if args.powertrain:
        raise ConfigError("--powertrain", args.powertrain, "only for the ring scenarios (your vTypes come from your files)")
    for flag in ("devices", "detect", "mitigate"):
        if getattr(args, flag, False):
            raise ConfigError(f"--{flag}", "", "only for the ring scenarios so far (not with --sumocfg)")
    if not args.targets:
        raise ConfigError("--targets", "", "required with --sumocfg, e.g. --targets fraction:0.05")
    if not args.window:
        raise ConfigError("--window", "", "required with --sumocfg, e.g. --window 60:90")
    for flag, value in (("--lookahead", args.lookahead), ("--fcd-radius", args.fcd_radius)):
        if not math.isfinite(value) or value < 0 or (flag == "--lookahead" and value == 0):
            raise ConfigError(flag, str(value), "expected a finite distance in m (> 0 for --lookahead, >= 0 for --fcd-radius)")
    params = parse_sets(args.sets)
    dotted = [k for k in params if "." in k]
    if dotted:
        raise ConfigError("--set", dotted[0], "with --sumocfg, --set takes attack parameters only (SUMO options go after --)")
    seed = args.seed
    spec = parse_targets(args.targets, seed or 0)
    schedule = parse_schedule(args.window, args.intermittent, args.random_onset, seed or 0)
    backend = "traci" if args.gui else args.backend
    result = run_sumocfg(
        args.sumocfg, args.out, attack=args.attack or "none", params=params, targets=spec, schedule=schedule, seed=seed,
        backend=backend, gui=args.gui, fcd_scope="none" if args.no_fcd else args.fcd_scope, fcd_radius_m=args.fcd_radius,
        sumo_args=list(getattr(args, "sumo_args", []) or []), lookahead_m=args.lookahead,
    )
    first = "none" if result.first_collision_s is None else f"{result.first_collision_s:.3f} s"
    print(f"{args.sumocfg} [attack {args.attack or 'none'}, {len(result.attacked)} vehicles attacked, windows {schedule.text()}]: "
          f"first collision {first}; outputs in {result.out_dir}")
    return 0
