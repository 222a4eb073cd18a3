"""Where a run's simulation comes from: the paper's ring (a Scenario) or a user's .sumocfg.

A source says how SUMO is started (its options and input files), when the run is over, what the
engine needs to know about the vehicles (fixed targets, IDM parameters), and how the metrics are
measured afterwards. The runner (sumo_attacks/run/runner.py) is the same for both.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import check_steps, check_within
from sumo_attacks.run.config import RunConfig
from sumo_attacks.run.fcd_metrics import FIGURE_FCD_FILE, fcd_file_name, metrics_groups
from sumo_attacks.run.instruments import outcome_observers
from sumo_attacks.run.metrics import PhaseMetrics
from sumo_attacks.run.sumo_outputs import RunOutputs
from sumo_attacks.run.source_base import COLLISION_OPTIONS, Measured, Prepared, fcd_options  # noqa: F401  (the sources' parts)
from sumo_attacks.run.phases import phases_for
from sumo_attacks.sumo.demand import fleet_types, write_ring_routes
from sumo_attacks.sumo.fcd import FCD_ATTRIBUTES, FIGURE_FCD_ATTRIBUTES
from sumo_attacks.sumo.network import ring_net_for
from sumo_attacks.sumo.options import MESOSIM_PROBLEM, switched_on, without_options

_LANE_CHANGES_LOST = "whose commanded steps lose SUMO's lane-change speed requests, read back for Krauss and IDM only"
_LANE_DROP = "on a two-lane road dropping to one"
#: SUMO car-following models whose commanded steps are not SUMO's own: model -> (why, what the commanded truth gave
#: against plain SUMO: targeted V_avg, 30 % targeted; docs/porting.md "Trajectory match with the own model")
UNMATCHED_MODELS = {
    "EIDM": ("whose own state (reaction time, acceleration memory) getFollowSpeed does not follow", "+1.9 % on a light grid"),
    "PWagner2009": ("which keeps state that getFollowSpeed does not follow", "-38 % on a one-lane road"),
    "SmartSK": ("whose randomness the plug-in does not apply to a command", "+9 to +21 % on a one-lane road and a lane drop"),
    "Daniel1": ("which was matched on a one-lane road but not where lanes merge", f"-14 to -22 % {_LANE_DROP}"),
    "W99": (_LANE_CHANGES_LOST, f"-26 % {_LANE_DROP}"),
    "Wiedemann": (_LANE_CHANGES_LOST, f"-29 to -36 % {_LANE_DROP}"),
    "CACC": (_LANE_CHANGES_LOST, f"-11 to +7 % {_LANE_DROP}"),
    "IDMM": (_LANE_CHANGES_LOST, f"-2.5 to -8.3 % {_LANE_DROP}"),
    "ACC": (_LANE_CHANGES_LOST, "-1.6 % over seven seeds, -7.0 % at one, on a motorway with a ramp merge"),
}

def source_for(config: RunConfig, devices=None):
    if getattr(config.scenario, "follow_model", None) == "cacc":  # a [platoon] scenario (run/platoon.py)
        from sumo_attacks.run.platoon import PlatoonSource  # lazy: a ring run does not load the platoon's modules

        return PlatoonSource(config)
    return RingSource(config, devices) if config.is_ring else SumocfgSource(config)


def fcd_name(config: RunConfig) -> str:
    """The FCD file a run has SUMO write: fcd.csv / fcd.xml (.gz with `--fcd gzip`), or for the figures'
    attribute set on a ring where every vehicle has a leader from the first step, SUMO's Parquet FCD
    (fcd.parquet: the figures' values at full precision, for about a third of the CSV's cost to SUMO,
    docs/outputs.md). SUMO's Parquet writer takes each column's type from the first row it writes and
    stops the simulation at a later value of another type: a vehicle without a leader writes the leader
    gap as the integer -1 where the others write a float (measured on SUMO 1.26 and 1.28, both ways
    round), so a ring where a vehicle can be without a leader at any step (several lanes, a single
    vehicle, a leader search shorter than the loop) keeps the CSV."""
    if config.fcd_attributes == "figures" and config.is_ring:
        scenario = config.scenario
        if (scenario.ring.lanes == 1 and scenario.fleet.vehicles >= 2
                and scenario.simulation.lookahead_m >= scenario.ring.length_m):
            return FIGURE_FCD_FILE
    return fcd_file_name(config.fcd_format, config.fcd)


def kept_fcd(config: RunConfig, work: Path) -> str | None:
    """The FCD file name to publish, None when the run drops its FCD (`--fcd drop`) or wrote none."""
    name = fcd_name(config)
    return name if config.fcd != "drop" and (work / name).is_file() else None


# ---------------------------------------------------------------------------------------- the ring

class RingSource:
    """The paper's ring: the network and routes are generated from the scenario into the work folder."""

    def __init__(self, config: RunConfig, devices=None):
        self.config = config
        self.scenario = config.scenario
        if devices is None and config.devices:
            from sumo_attacks.run.devices import Devices  # lazy: loads numpy

            devices = Devices()
        self.devices = devices

    def check(self) -> None:
        pass  # a Scenario is validated whole when it is made

    def _observers(self) -> list:
        config, scenario = self.config, self.scenario
        if config.mitigation:
            from sumo_attacks.run.mitigation import mitigation_for  # lazy: loads numpy

            return [mitigation_for(scenario, lean=config.lean_mitigation)]
        if config.detection:
            from sumo_attacks.run.detection import detection_observer

            return [detection_observer(scenario)]
        return []

    def prepare(self, work: Path) -> Prepared:
        scenario, sim = self.scenario, self.scenario.simulation
        net = ring_net_for(scenario.ring, work)
        routes = write_ring_routes(scenario, work / "ring.rou.xml")
        targets = scenario.attack.targets
        if self.devices is not None:
            self.devices.prepare_routes(routes, targets)
        args = [
            "--net-file", str(net),
            "--route-files", str(routes),
            "--step-length", f"{sim.step_length_s:.3f}",
            "--end", f"{sim.duration_s:.3f}",
            "--seed", str(sim.seed),
            "--default.speeddev", "0",
            *COLLISION_OPTIONS,
            "--collision-output", str(work / "collisions.xml"),
            # every message, warning and error into sumo.log (kept in the output folder); warnings
            # (collisions, emergency braking) off the terminal: --no-warnings only detaches them
            # from stderr, --error-log on the same file re-attaches them to the log
            "--log", str(work / "sumo.log"),
            "--error-log", str(work / "sumo.log"),
            "--no-warnings", "true",
            "--no-step-log", "true",
            "--duration-log.disable", "true",
        ]

        # the metrics, energy and severity come from the live FCD (run/live_fcd.py); SUMO writes the
        # FCD file only when the run keeps it
        from sumo_attacks.run.live_fcd import LiveFcd  # lazy: loads numpy, pyarrow

        devices = self.devices
        self.live = LiveFcd(scenario.phases, sim.lookahead_m,
                            energy=devices is not None and devices.energy and devices.energy_source == "fcd")
        self.fcd_name = fcd_name(self.config)
        if self.config.fcd != "drop":
            if self.config.fcd_attributes == "figures":  # reproduce's figure runs (docs/outputs.md)
                attributes, extra = FIGURE_FCD_ATTRIBUTES, ()
            else:
                attributes, extra = FCD_ATTRIBUTES, devices.fcd_attributes() if devices else ()
            args += fcd_options(work / self.fcd_name, sim.lookahead_m, extra, attributes)
        if self.devices is not None:
            args += self.devices.sumo_args(work, targets)
        types = fleet_types(scenario)
        end = sim.duration_s - 1e-9

        receivers = sorted({str(k) for k in scenario.fleet.acc_vehicles} | set(targets), key=lambda v: (len(v), v))
        outcome = outcome_observers(self.config, fcd_file=None, collisions_file=work / "collisions.xml",
                                    receivers=receivers, idm_for=lambda vid: types[vid].idm,
                                    peak_decel_from=self.live.peak_decel_mps2)
        return Prepared(
            sumo_args=args,
            finished=lambda session: session.time_s >= end,
            collisions_file=work / "collisions.xml",
            observers=[self.live] + self._observers() + outcome,
            engine_options={"targets": targets, "idm_for": lambda vid: types[vid].idm,
                            "emergency_decel_mps2": sim.emergency_decel_mps2,
                            # the generated ring has no light, lane end, slower lane or crossing
                            # junction: SUMO's junction rules never bind there (the ring goldens are
                            # the same with them), so they are not polled
                            "junction_rules": False},
        )

    def measure(self, work: Path, engine, step_length_s: float, last_time_s: float, first: float | None) -> Measured:
        scenario, scan = self.scenario, self.live.result()
        if self.devices is not None:  # the metrics and the device columns (the live FCD's one pass)
            metrics, device_rows, energy_rows = self.devices.measure(work, scenario, step_length_s, first, scan=scan)
        else:
            metrics = scan.metrics(None, first)
            device_rows, energy_rows = None, []
        return Measured(metrics, [], tuple(scenario.attack.targets), device_rows, energy_rows, devices=self.devices,
                        fcd_file=kept_fcd(self.config, work))

    def describe(self, engine, prepared: Prepared, step_length_s: float, last_time_s: float) -> dict:
        scenario = self.scenario
        out = {
            "scenario": scenario.name,
            "scenario_file": scenario.source,
            "config": scenario.to_dict(),
            "seed": scenario.simulation.seed,
            "powertrain": scenario.fleet.powertrain,
            "step_length_s": step_length_s,
            "follow_model": self.config.plan.follow_model,
            "attacked": list(scenario.attack.targets),
            "window_s": list(scenario.attack.window_s),
        }
        if self.devices is not None:
            out["devices"] = self.devices.describe()
        return out


# ------------------------------------------------------------------------------- a user's sumocfg

class SumocfgSource:
    """A user's SUMO configuration, run unchanged plus the plug-in's own outputs and `--` options."""

    def __init__(self, config: RunConfig):
        self.config = config
        self._cfg = None

    @property
    def cfg(self):
        if self._cfg is None:
            from sumo_attacks.sumo.sumocfg import read_sumocfg  # lazy: a ring run does not load the sumocfg reader

            self._cfg = read_sumocfg(Path(self.config.sumocfg), list(self.config.sumo_args))
        return self._cfg

    def check(self) -> None:
        cfg, plan, source = self.cfg, self.config.plan, str(self.config.sumocfg)
        for name in ("remote-port", "num-clients"):  # before: SUMO waited for a TraCI client that never came
            given = _extra_option(self.config.sumo_args, name)
            if given is not None or cfg.options.get(name) not in (None, "", "0"):
                where = (f"-- --{name}", given) if given is not None else (source, name)
                raise ConfigError(*where, "SUMO would wait for a TraCI client of yours; sumo-attacks runs SUMO itself "
                                  "(to drive SUMO from your own TraCI script, use sumo_attacks.attach there)")
        if self.config.plan.seed is not None and switched_on(cfg.options, self.config.sumo_args, "random") == "args":
            raise ConfigError("-- --random", "", f"seeds SUMO from the clock, in place of --seed {self.config.plan.seed}: "
                              "give one of them")
        meso = switched_on(cfg.options, self.config.sumo_args, "mesosim")
        if meso is not None:
            raise ConfigError(*((source, "mesosim") if meso == "file" else ("-- --mesosim", "")), MESOSIM_PROBLEM)
        spec = plan.target_spec
        if spec.type_id is not None and spec.type_id in cfg.distributions:
            raise ConfigError("--targets", spec.text, f"{spec.type_id!r} is a vTypeDistribution in {source}: name one of its vTypes")
        determinable = bool(cfg.known_ids.vehicles or cfg.known_ids.flows)
        spec.validate(cfg.type_ids, cfg.known_ids if determinable else None, source)
        def named(option: str) -> str:  # where the value came from: after `--`, or the file
            return f"-- --{option}" if _extra_option(self.config.sumo_args, option) is not None else f"{source} {option}"

        check_within(plan.schedule, cfg.begin_s, cfg.end_s, named("end"), begin_source=named("begin"))
        check_steps(plan.schedule, cfg.step_length_s, cfg.begin_s, named("step-length"))

    def prepare(self, work: Path) -> Prepared:
        """SUMO's options and the observers of the run (runner.run has called check() already)."""
        cfg, config = self.cfg, self.config
        warnings: list[str] = []  # logged once SUMO has started: a start that fails says only why (one line)

        def warn(message: str, *args) -> None:
            warnings.append(message % args)

        # a sweep's runs each write the configuration's outputs into their folders (run/sumo_outputs.py)
        self.outputs = outputs = RunOutputs(cfg, list(config.sumo_args), work, into_run=config.sumo_outputs == "run")
        extra = outputs.extra
        user_collisions = _extra_option(extra, "collision-output")
        collision_file = (Path.cwd() / user_collisions) if user_collisions else cfg.output_path("collision-output")
        args = ["-c", str(cfg.path), *outputs.args]
        outputs.own(work / "sumo.log")
        if collision_file is None:
            collision_file = outputs.own(work / "collisions.xml")
            args += ["--collision-output", str(collision_file)]
        else:
            collision_file = outputs.theirs(collision_file)
        if "no-step-log" not in cfg.options:
            args += ["--no-step-log", "true"]
        # collisions at physical contact, and the colliding vehicles stay (the user's choice wins)
        for name, value in (("collision.action", "warn"), ("collision.mingap-factor", "0")):
            if name not in cfg.options and _extra_option(extra, name) is None:
                args += [f"--{name}", value]
        self.fcd_scope = config.fcd_scope
        spec = config.plan.target_spec
        if self.fcd_scope == "attacked":
            fcd_ids = cfg.candidate_ids(
                lambda vid, type_id: (spec.ids is None or vid in spec.ids) and spec.drawn(vid) and _may_have_type(spec, type_id, cfg)
            )
            if fcd_ids is None:
                warn("--fcd-scope attacked: the vehicles of %s cannot be listed in advance; writing FCD for all", config.sumocfg)
                self.fcd_scope = "all"

        self.fcd_name = fcd_name(config)
        self.fcd_path = work / self.fcd_name
        self.users_fcd = None
        theirs = _users_fcd(cfg, extra) if self.fcd_scope != "none" else None
        if theirs is not None and self.fcd_scope == "all" and not theirs[0].name.endswith(".parquet"):
            # SUMO writes one FCD output: the user's, with the attributes the metrics read added to theirs
            path, attributes = theirs
            wanted = attributes + tuple(a for a in FCD_ATTRIBUTES if a not in attributes)
            args += fcd_options(path, config.plan.lookahead_m, attributes=wanted)
            extra = without_options(extra, ("fcd-output", "fcd-output.attributes"))  # given once, above
            self.fcd_path = self.users_fcd = outputs.theirs(path)
        elif theirs is not None:
            # --fcd-scope attacked would thin the user's FCD to the attacked vehicles; SUMO 1.28's Parquet
            # FCD refuses the leader attributes: the plug-in's FCD replaces theirs
            warn("%s asks SUMO for an FCD output (%s), which this run replaces by its own (%s of the run "
                 "folder: %s); --no-fcd keeps yours (and writes no metrics)", config.sumocfg, theirs[0],
                 self.fcd_name, "--fcd-scope attacked" if self.fcd_scope == "attacked"
                 else "SUMO's Parquet FCD refuses the leader attributes the metrics read")
        if self.fcd_scope != "none":
            from sumo_attacks.sumo.sumocfg import fcd_device_params, fcd_thinning

            for name, value in fcd_thinning(cfg, extra, own_explicit=self.fcd_scope == "attacked"):
                warn("%s: %s %s thins the FCD SUMO writes (to fewer vehicles, steps or places), and this run's "
                     "metrics and severity are computed from that FCD", config.sumocfg, name, value)
            for file, key, value, elements in fcd_device_params(cfg):
                shown = ", ".join(elements[:3]) + (f" and {len(elements) - 3} more" if len(elements) > 3 else "")
                warn("%s: param %s=%s on %s keeps vehicles out of the FCD SUMO writes, and this run's metrics "
                     "and severity are computed from that FCD", file, key, value, shown)
        if self.fcd_scope != "none" and self.users_fcd is None:
            args += fcd_options(outputs.own(work / self.fcd_name), config.plan.lookahead_m)
            if self.fcd_scope == "attacked":
                # SUMO-native filtering: only the named vehicles carry the fcd device (each row also
                # carries its leader's id, gap and speed); a radius adds every vehicle around them
                args += ["--device.fcd.explicit", ",".join(fcd_ids or []) or "__none__"]
                if config.fcd_radius_m > 0:
                    args += ["--device.fcd.radius", f"{config.fcd_radius_m:g}"]
        commands = config.plan.attack not in ("none", "truth") or config.plan.command_truth  # truth alone: SUMO drives
        if commands and config.plan.follow_model == "own":
            for model, (why, measured) in UNMATCHED_MODELS.items():
                unmatched = sorted(t for t, info in cfg.vtypes.items() if info.car_follow_model == model)
                if unmatched:
                    warn("%s: vType(s) %s use %s, %s (the commanded truth's V_avg: %s): in the steps the attack "
                         "commands, such a vehicle is not driven as SUMO's %s would drive it (docs/porting.md)",
                         config.sumocfg, ", ".join(unmatched[:3]) + (" ..." if len(unmatched) > 3 else ""), model,
                         why, measured, model)
        clock_seed = switched_on(cfg.options, config.sumo_args, "random")  # "file", "args" (check(): no seed) or None
        if config.plan.seed is not None:
            args += ["--seed", str(config.plan.seed)]
            if clock_seed == "file":  # SUMO's seed from the clock would replace the run's
                args += ["--random", "false"]
                warn("%s: random true seeds SUMO from the clock, which would replace the run's --seed: switched off "
                     "for the run", config.sumocfg)
        elif clock_seed:
            warn("%s: SUMO's random seeds it from the clock: this run cannot be rerun identically (give --seed N)",
                 config.sumocfg if clock_seed == "file" else "-- --random")
        args += extra
        self.sumo_args = args
        end, begin = cfg.end_s, cfg.begin_s

        def finished(session) -> bool:
            t = session.time_s
            if end is not None:  # as sumo: to the end, with or without vehicles (its detectors' last intervals)
                return t >= end - 1e-9
            return session.expected_vehicles() <= 0 and t > begin  # no end: all have left and none is to come, as sumo ends

        outcome = outcome_observers(config, fcd_file=self.fcd_path if self.fcd_scope != "none" else None,
                                    collisions_file=collision_file)
        return Prepared(sumo_args=args, finished=finished, collisions_file=collision_file, observers=outcome,
                        engine_options={"delta_of": cfg.delta_of,
                                        "vtype_of": cfg.vtypes.get}, warnings=warnings,
                        after_close=outputs.after_close)

    def measure(self, work: Path, engine, step_length_s: float, last_time_s: float, first: float | None) -> Measured:
        targeted_ids = engine.targeted
        if not targeted_ids:
            raise ConfigError("--targets", self.config.plan.targets, f"matched no vehicle of {self.config.sumocfg} during the run")
        phases = phases_for(self.config.plan.schedule, self.cfg.begin_s, last_time_s + step_length_s)
        all_metrics: list[PhaseMetrics] = []
        targeted: list[PhaseMetrics] = []
        rows = None
        if self.fcd_scope != "none":
            # over the targeted vehicles (the spec's draw, the same with and without an attack, so an
            # attacked run and its baseline compare like with like); `attacked` is a subset of them
            all_metrics, targeted = metrics_groups(self.fcd_path, phases, targeted_ids, first, self.fcd_scope == "all")
            rows = [dict(m.row(), group="targeted", vehicles=m.vehicles) for m in targeted]
            rows += [dict(m.row(), group="all", vehicles=m.vehicles) for m in all_metrics]
        kept = kept_fcd(self.config, work) if self.users_fcd is None else None  # the user's FCD stays where they asked for it
        return Measured(all_metrics, targeted, tuple(engine.attacked), metrics_rows=rows, fcd_file=kept)

    def describe(self, engine, prepared: Prepared, step_length_s: float, last_time_s: float) -> dict:
        config = self.config
        return {
            "gui": config.gui,
            # the folder the run's relative paths (the .sumocfg, files named after `--`) are relative to: rerun works from it
            "cwd": os.getcwd(),
            "sumocfg": str(self.cfg.path),
            "sumo_args": self.sumo_args,
            "extra_sumo_args": list(config.sumo_args),
            "seed": config.plan.seed,
            "step_length_s": step_length_s,
            "end_s": last_time_s,
            "follow_model": config.plan.follow_model,
            "targets": config.plan.targets,
            "targeted": engine.targeted,
            "attacked": engine.attacked,
            "windows_s": [list(w) for w in config.plan.windows_s],
            "fcd_scope": self.fcd_scope,
            "users_fcd": self.outputs.recorded_path(self.users_fcd) if self.users_fcd is not None else None,
            "fcd_radius_m": config.fcd_radius_m if self.fcd_scope == "attacked" else None,
            "lookahead_m": config.plan.lookahead_m,
            **self.outputs.record(),  # the configuration's outputs in the run's folder (a sweep's runs)
        }


#: the attributes SUMO writes in an FCD output when `fcd-output.attributes` names none (SUMO 1.28, measured)
SUMO_DEFAULT_FCD_ATTRIBUTES = ("x", "y", "angle", "type", "speed", "pos", "lane", "slope")


def _users_fcd(cfg, extra: Sequence[str]) -> tuple[Path, tuple[str, ...]] | None:
    """(the FCD output the user's configuration asks SUMO for, its attributes), None when it asks for
    none. An option after `--` wins over the file's, and its path is read from the working folder,
    the file's from the file's folder, as SUMO reads them."""
    given = _extra_option(extra, "fcd-output")
    path = Path.cwd() / given if given else cfg.output_path("fcd-output")
    if path is None:
        return None
    text = _extra_option(extra, "fcd-output.attributes") or cfg.options.get("fcd-output.attributes") or ""
    named = tuple(a for a in text.replace(" ", ",").split(",") if a)
    return Path(path), named or SUMO_DEFAULT_FCD_ATTRIBUTES


def _extra_option(args: Sequence[str], name: str) -> str | None:
    for i, a in enumerate(args):
        if a == f"--{name}" and i + 1 < len(args):
            return args[i + 1]
        if a.startswith(f"--{name}="):
            return a.split("=", 1)[1]
    return None


def _may_have_type(spec, written_type: str, cfg) -> bool:
    """Whether a vehicle written with this type can be of the spec's type (distributions: maybe)."""
    if spec.type_id is None or written_type == spec.type_id:
        return True
    return written_type in cfg.distributions

