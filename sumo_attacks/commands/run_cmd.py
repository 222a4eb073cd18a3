"""`sumo-attacks run SCENARIO ...` or `sumo-attacks run --sumocfg FILE ... [-- SUMO_OPTIONS]`: one
simulation, its outputs in --out. With --sumocfg the user's own SUMO configuration runs unchanged
(docs/porting.md); everything after a bare `--` is passed to SUMO."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_attacks.commands.options import add_fcd_options, fcd_settings, parse_sets, path_arg
from sumo_attacks.core.errors import ConfigError

#: settings key -> the option that sets it (errors name the option)
OPTION_OF = {
    "scenario": "SCENARIO", "sumocfg": "--sumocfg", "powertrain": "--powertrain", "attack": "--attack", "targets": "--targets",
    "window": "--window", "intermittent": "--intermittent", "random_onset": "--random-onset", "no_fcd": "--no-fcd",
    "fcd_scope": "--fcd-scope", "fcd_radius_m": "--fcd-radius", "lookahead_m": "--lookahead", "follow_model": "--follow-model",
    "command_truth": "--command-truth",
    "devices": "--devices", "detection": "--detect", "mitigation": "--mitigate", "gui": "--gui", "seed": "--seed",
    "backend": "--backend", "sumo_args": "--", "messages": "--messages", "message_rate_hz": "--message-rate",
    "fcd": "--fcd", "fcd_format": "--fcd-format", "sumo_outputs": "--sumo-outputs",
}


def register(sub) -> None:
    p = sub.add_parser("run", help="run one scenario (a bundled name such as paper-IV, or a .toml file) or your own .sumocfg",
                       epilog="Options after a bare `--` go to SUMO unchanged (with --sumocfg), e.g. `-- --end 600`.")
    p.add_argument("scenario", metavar="SCENARIO", nargs="?", help="paper-I .. paper-IV, or a path to a scenario file (omit with --sumocfg)")
    p.add_argument("--sumocfg", type=path_arg, metavar="FILE", help="run your own SUMO configuration instead of a scenario")
    p.add_argument("--powertrain", choices=("ev", "ice"), help="powertrain of the ACC vehicles (default: the file's)")
    p.add_argument("--attack", metavar="NAME", help="attack to inject (see `sumo-attacks attacks`); default: the file's")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", dest="sets", default=[],
                   help="attack parameter by bare name (delay_s=6) or scenario field (simulation.seed=3); repeatable")
    p.add_argument("--targets", metavar="SPEC",
                   help="attacked vehicles: ids:1,5,6 (ring); with --sumocfg also type:TYPEID, fraction:0.05, fraction:0.1,type:T")
    p.add_argument("--window", metavar="START:END[,START:END]", help="attack window(s) in seconds, e.g. 60:90 or 60:90,120:150")
    p.add_argument("--plan", type=path_arg, metavar="FILE",
                   help="(--sumocfg) a plan file: attack, params, targets, windows, follow model, outputs (docs/porting.md); options given here win")
    p.add_argument("--intermittent", metavar="ON:PERIOD", help="(--sumocfg) on for ON s at the start of every PERIOD s within --window")
    p.add_argument("--random-onset", metavar="DURATION", help="(--sumocfg) one DURATION s window at a seeded random start within --window")
    p.add_argument("--no-fcd", action="store_true", help="(--sumocfg) write no FCD of the plug-in's (and no metrics.csv): fastest; "
                   "an fcd-output of your own .sumocfg is then written as you configured it")
    p.add_argument("--fcd-scope", choices=("all", "attacked"),
                   help="(--sumocfg) FCD of all vehicles, or of the targeted ones only (see --fcd-radius)")
    p.add_argument("--fcd-radius", type=float, metavar="M",
                   help="(--sumocfg, --fcd-scope attacked) also record every vehicle within M m of a targeted one")
    add_fcd_options(p)
    p.add_argument("--sumo-outputs", choices=("config", "run"),
                   help="(--sumocfg) the outputs your configuration asks for (tripinfo, detectors, ...): where it says "
                        "(config, the default), or this run's own copies in DIR/sumo-outputs/ and SUMO's messages in "
                        "DIR/sumo.log (run: for runs of one configuration at once; a sweep's default)")
    p.add_argument("--lookahead", type=float, metavar="M", help="leader search distance in m (default: the scenario's, or 1000)")
    p.add_argument("--follow-model", choices=("own", "idm"),
                   help="the car-following the attack corrupts: the vehicle's own SUMO model, or the paper's IDM "
                        "(default: idm on the ring scenarios, own with --sumocfg; docs/porting.md)")
    p.add_argument("--command-truth", action="store_true",
                   help="(--follow-model own) command the taken-over vehicles also in the steps where the attack "
                        "passes them the truth, or an input their own model drives as the truth; by default SUMO "
                        "drives them in those steps, as in plain SUMO (use it with --attack truth to measure what "
                        "the commanding itself changes on your network)")
    p.add_argument("--devices", action="store_true",
                   help="(ring) SUMO's SSM device on the attacked vehicles and its energy models: min TTC, max DRAC and "
                        "kWh/100 km or l/100 km columns in metrics.csv, energy.csv (docs/beyond.md)")
    p.add_argument("--detect", action="store_true",
                   help="(ring) run the detectors (consistency, plausibility, residual) on the ACC vehicles: "
                        "detection.csv, detection_summary.csv")
    p.add_argument("--mitigate", action="store_true",
                   help="(ring) fall back to a sensor-only IDM while the consistency detector alarms (implies --detect): "
                        "mitigation.csv")
    p.add_argument("--messages", choices=("veremi", "veremi-gz"),  # run/config.py: MESSAGE_FORMATS
                   help="write the V2X messages the ACC vehicles receive, labelled, into DIR/messages/ "
                        "in the VeReMi Extension layout (docs/messages.md); veremi-gz: its JSON files gzip-compressed")
    p.add_argument("--message-rate", type=float, metavar="HZ", help="beacon rate of --messages in Hz (default 10)")
    p.add_argument("--gui", action="store_true", help="watch the run in sumo-gui (implies --backend traci)")
    p.add_argument("--seed", type=int, metavar="N", help="SUMO's random seed")
    p.add_argument("--backend", choices=("libsumo", "traci"), help="how to talk to SUMO (default libsumo; traci with --gui)")
    p.add_argument("--out", required=True, type=path_arg, metavar="DIR", help="output folder")
    p.set_defaults(handler=handle, accepts_sumo_args=True)


def settings_from(args: argparse.Namespace) -> dict:
    """The flat run settings the options stand for (sumo_attacks/run/config.py: RUN_KEYS)."""
    settings = parse_sets(args.sets)
    if args.sumocfg is not None:
        dotted = [k for k in settings if "." in k]
        if dotted:
            raise ConfigError("--set", dotted[0], "with --sumocfg, --set takes attack parameters only (SUMO options go after --)")
        if args.scenario is not None:
            raise ConfigError("run", args.scenario, "give either SCENARIO or --sumocfg FILE, not both")
        settings["sumocfg"] = str(args.sumocfg)
    elif args.scenario is not None:
        settings["scenario"] = args.scenario
    else:
        raise ConfigError("run", "SCENARIO", "give a scenario (paper-I .. paper-IV or a .toml file) or --sumocfg FILE")
    for key, value in (("powertrain", args.powertrain), ("attack", args.attack), ("targets", args.targets), ("window", args.window),
                       ("intermittent", args.intermittent), ("random_onset", args.random_onset), ("fcd_scope", args.fcd_scope),
                       ("fcd_radius_m", args.fcd_radius), ("lookahead_m", args.lookahead), ("follow_model", args.follow_model),
                       ("seed", args.seed), ("backend", args.backend), ("messages", args.messages),
                       ("message_rate_hz", args.message_rate), ("sumo_outputs", args.sumo_outputs)):
        if value is not None:
            settings[key] = value
    for key, flag in (("no_fcd", args.no_fcd), ("devices", args.devices), ("detection", args.detect),
                      ("mitigation", args.mitigate), ("gui", args.gui), ("command_truth", args.command_truth)):
        if flag:
            settings[key] = True
    settings.update(fcd_settings(args))
    if getattr(args, "sumo_args", None):
        settings["sumo_args"] = list(args.sumo_args)
    if getattr(args, "plan", None) is not None:
        if args.sumocfg is None:
            raise ConfigError("--plan", str(args.plan), "only with --sumocfg (a ring scenario file holds its own plan)")
        from sumo_attacks.run.plan_file import load_plan

        settings = {**load_plan(args.plan, given=frozenset(settings)).settings, **settings}
    if settings.get("gui") and settings.get("backend") == "libsumo":
        raise ConfigError("--gui", "", "needs the traci backend (sumo-gui runs as its own process)")
    if args.sumocfg is not None and args.powertrain:
        raise ConfigError("--powertrain", args.powertrain, "only for the ring scenarios (your vTypes come from your files)")
    return settings


def handle(args: argparse.Namespace) -> int:
    from sumo_attacks.run.config import from_settings
    from sumo_attacks.run import isolation

    settings = settings_from(args)
    config = from_settings(settings, "", lambda key: OPTION_OF.get(key, f"--set {key}"))
    result = isolation.run_isolated(config, args.out)  # in a child process: a SUMO crash is an error, not our death
    first = "none" if result.first_collision_s is None else f"{result.first_collision_s:.3f} s"
    if config.is_ring:
        scenario = config.scenario
        print(f"{scenario.name} [{getattr(scenario, 'fleet', None) and scenario.fleet.powertrain or 'cacc'}, attack {scenario.attack.name}]: "
              f"first collision {first}; outputs in {result.out_dir}")
    else:
        print(f"{config.sumocfg} [attack {config.plan.attack}, {len(result.attacked)} vehicles attacked, "
              f"windows {config.plan.schedule.text()}]: first collision {first}; outputs in {result.out_dir}")
    return 0
