"""Run one experiment: build the SUMO inputs, drive the simulation, write the outputs.

The runner knows nothing about any particular attack: it hands every step to the controllers
it was given (the attack controller, later detectors), so a controller can take over chosen
vehicles without the runner changing.
"""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, Sequence

from sumo_attacks import __version__
from sumo_attacks.attacks import build_attack
from sumo_attacks.run.scenario import Scenario
from sumo_attacks.run.controller import AttackController
from sumo_attacks.sumo.demand import fleet_types, write_ring_routes
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.sumo.fcd import FCD_ATTRIBUTES, Collision, read_collisions
from sumo_attacks.run.metrics import PhaseMetrics, metrics_from_fcd
from sumo_attacks.sumo.network import ring_net_for
from sumo_attacks.run.outputs import prepare_out_dir, collisions_csv, json_text, metrics_csv, move_atomic, write_text_atomic
from sumo_attacks.core.schedule import Schedule
from sumo_attacks.sumo.session import SumoSession

OUTPUT_FILES = ("fcd.xml", "collisions.csv", "metrics.csv", "run.json", "sumo.log")


class StepController(Protocol):
    def after_step(self, session: SumoSession) -> None: ...


@dataclass(frozen=True)
class RunResult:
    out_dir: Path
    metrics: list[PhaseMetrics]
    collisions: list[Collision]
    first_collision_s: float | None
    attacked: tuple[str, ...]
    wall_time_s: float
    summary: dict


def sumo_arguments(scenario: Scenario, net: Path, routes: Path, work: Path, write_fcd: bool,
                   extra_fcd_attributes: Sequence[str] = ()) -> list[str]:
    sim = scenario.simulation
    args = [
        "--net-file", str(net),
        "--route-files", str(routes),
        "--step-length", f"{sim.step_length_s:.3f}",
        "--end", f"{sim.duration_s:.3f}",
        "--seed", str(sim.seed),
        "--default.speeddev", "0",
        "--collision.action", "warn",
        "--collision.mingap-factor", "0",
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
    if write_fcd:
        args += [
            "--fcd-output", str(work / "fcd.xml"),
            "--fcd-output.attributes", ",".join(FCD_ATTRIBUTES + tuple(extra_fcd_attributes)),
            "--fcd-output.max-leader-distance", f"{sim.lookahead_m:g}",
        ]
    return args


def attack_controller(scenario: Scenario, control_baseline: bool = False) -> AttackController | None:
    """The controller of the scenario's attack; None for `none` (SUMO's IDM drives everyone)."""
    attack = build_attack(scenario.attack.name, scenario.attack.params_dict)
    if scenario.attack.name == "none" and not control_baseline:
        return None
    types = fleet_types(scenario)
    sim = scenario.simulation
    return AttackController(
        attack=attack,
        targets=scenario.attack.targets,
        schedule=Schedule.single(*scenario.attack.window_s),
        idm_for=lambda vid: types[vid].idm,
        emergency_decel_mps2=sim.emergency_decel_mps2,
        speed_mode=sim.speed_mode,
        lookahead_m=sim.lookahead_m,
    )


def run_scenario(
    scenario: Scenario,
    out_dir: Path,
    *,
    backend: str = "libsumo",
    gui: bool = False,
    control_baseline: bool = False,
    extra_controllers: Sequence[StepController] = (),
    devices=None,
) -> RunResult:
    """Run a ring scenario and write fcd.xml, collisions.csv, metrics.csv and run.json into out_dir.

    `devices` (a `sumo_attacks.run.devices.Devices`) adds SUMO's SSM and emission devices and their
    columns to metrics.csv. An extra controller with `attach(controller)` is handed the attack
    controller (None for the baseline) before the run, and one with `finish(out_dir, first_collision_s)`
    writes its own outputs after it (sumo_attacks/run/detection.py).
    """
    out_dir = prepare_out_dir(out_dir)
    work = Path(tempfile.mkdtemp(prefix=".run-", dir=out_dir))
    started = time.perf_counter()
    try:
        net = ring_net_for(scenario.ring, work)
        routes = write_ring_routes(scenario, work / "ring.rou.xml")
        if devices is not None:
            devices.prepare_routes(routes, scenario.attack.targets)
        controller = attack_controller(scenario, control_baseline)
        for c in extra_controllers:
            if hasattr(c, "attach"):
                c.attach(controller)
        controllers: list[StepController] = ([controller] if controller else []) + list(extra_controllers)
        session = SumoSession(backend=backend, gui=gui)
        device_args = devices.sumo_args(work, scenario.attack.targets) if devices is not None else []
        fcd_extra = devices.fcd_attributes() if devices is not None else ()
        session.start(sumo_arguments(scenario, net, routes, work, write_fcd=True, extra_fcd_attributes=fcd_extra) + device_args)
        try:
            sumo_version = session.version
            end = scenario.simulation.duration_s - 1e-9
            while session.time_s < end:
                session.step()
                for c in controllers:
                    c.after_step(session)
            step_length_s = session.step_length_s
        finally:
            session.close()
        collisions = read_collisions(work / "collisions.xml")
        first = collisions[0].time_s if collisions else None
        if devices is not None:  # the metrics and the device columns (one pass over fcd.xml)
            metrics, device_rows, energy_rows = devices.measure(work, scenario, step_length_s, first)
        else:
            metrics = metrics_from_fcd(work / "fcd.xml", scenario.phases, first_collision_s=first)
            device_rows, energy_rows = None, []
        wall = time.perf_counter() - started
        attack = controller.attack if controller else build_attack(scenario.attack.name, scenario.attack.params_dict)
        summary = {
            "package": "sumo-attacks",
            "package_version": __version__,
            "sumo_version": sumo_version,
            "backend": backend,
            "scenario": scenario.name,
            "scenario_file": scenario.source,
            "config": scenario.to_dict(),
            "seed": scenario.simulation.seed,
            "powertrain": scenario.fleet.powertrain,
            "step_length_s": step_length_s,
            "attack": {"name": attack.name, "params": dataclasses.asdict(attack)},
            "attacked": list(scenario.attack.targets),
            "window_s": list(scenario.attack.window_s),
            "first_collision_s": first,
            "collisions": len(collisions),
            "wall_time_s": round(wall, 3),
        }
        # the previous run.json goes first: from here on the folder holds no finished run until
        # the new run.json is written, last
        (out_dir / "run.json").unlink(missing_ok=True)
        if devices is not None:
            summary["devices"] = devices.describe()
            devices.publish(out_dir, work, energy_rows)
        for c in extra_controllers:
            if hasattr(c, "describe"):  # recorded, so run.json says e.g. that a run was mitigated
                summary.setdefault("controllers", []).append(c.describe())
            if hasattr(c, "finish"):
                c.finish(out_dir, first, collisions)
        _publish(out_dir, work, collisions, metrics, summary, device_rows)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return RunResult(out_dir, metrics, collisions, first, scenario.attack.targets, wall, summary)


def _publish(out_dir: Path, work: Path, collisions, metrics, summary: dict, device_rows=None) -> None:
    """Move the finished outputs into place; run.json goes last and marks the run complete."""
    move_atomic(work / "fcd.xml", out_dir / "fcd.xml")
    if (work / "sumo.log").is_file():
        move_atomic(work / "sumo.log", out_dir / "sumo.log")
    write_text_atomic(out_dir / "collisions.csv", collisions_csv(collisions))
    if device_rows is None:
        write_text_atomic(out_dir / "metrics.csv", metrics_csv(metrics))
    else:
        from sumo_attacks.run.devices import metrics_csv_with_devices

        write_text_atomic(out_dir / "metrics.csv", metrics_csv_with_devices(metrics, device_rows))
    write_text_atomic(out_dir / "run.json", json_text(summary))


def run_settings(settings, out_dir: Path, source: str = "settings"):
    """One run from flat settings (the `run` options as keys; see sumo_attacks/run/config.py) into out_dir.

    Every entry point that starts a run (CLI, api, sweeps, reproduce, beyond, rerun) comes here.
    """
    settings = dict(settings)
    if "sumocfg" in settings:
        from sumo_attacks.campaigns.sweep import run_sumocfg

        return run_sumocfg(settings, Path(out_dir))
    flags = {k: settings.pop(k) for k in ("devices", "detection", "mitigation", "lean_mitigation") if k in settings}
    if any(flags.values()):
        from sumo_attacks.campaigns.beyond import run_beyond_one

        return run_beyond_one(settings, Path(out_dir), mitigate=flags.get("mitigation", False),
                              devices=flags.get("devices", False), detection=flags.get("detection", False),
                              lean_mitigation=flags.get("lean_mitigation", False))
    from sumo_attacks import api

    return api.run(settings, Path(out_dir))
