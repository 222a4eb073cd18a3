"""The one runner: start SUMO for a RunConfig, attach the engine, step, publish the outputs.

The runner knows nothing about any particular attack or source: the source (the paper's ring or
a user's .sumocfg, sumo_attacks/run/sources.py) says how SUMO is started and when the run ends;
the engine (sumo_attacks/run/engine.py) does the per-step work as a step listener, exactly as it
does in a user's own TraCI script through `sumo_attacks.attach`.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from sumo_attacks import __version__
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run.config import RunConfig, from_settings, plan_of_scenario
from sumo_attacks.run.engine import AttackEngine
from sumo_attacks.run.metrics import PhaseMetrics
from sumo_attacks.run.outputs import prepare_out_dir
from sumo_attacks.run.publish import publish_run
from sumo_attacks.run.sources import source_for
from sumo_attacks.sumo.fcd import Collision, read_collisions
from sumo_attacks.sumo.session import SumoSession
from sumo_attacks.sumo.versions import check_sumo_versions
from sumo_attacks.sumo.written import check_written

OUTPUT_FILES = ("fcd.csv", "fcd.csv.gz", "fcd.xml", "fcd.xml.gz", "collisions.csv", "metrics.csv", "run.json", "sumo.log")


@dataclass(frozen=True)
class RunResult:
    out_dir: Path
    metrics: list[PhaseMetrics]
    collisions: list[Collision]
    first_collision_s: float | None
    attacked: tuple[str, ...]
    wall_time_s: float
    summary: dict
    targeted_metrics: list = field(default_factory=list)  # --sumocfg runs: PhaseMetrics over the targeted vehicles
    config: RunConfig | None = None


SumocfgResult = RunResult  # the name --sumocfg callers used


def run(config: RunConfig, out_dir: Path, *, observers: Sequence = (), devices=None) -> RunResult:
    """Run `config` and write its outputs into out_dir (run.json last: docs/outputs.md).

    `observers` are extra step observers (with `after_step(session)`, and optionally
    `attach(controller)`, `describe()`, `finish(folder, first_collision_s)`, which writes into the
    staging folder that becomes out_dir); `devices` a `sumo_attacks.run.devices.Devices` other than
    the default one `config.devices` switches on.
    """
    config.check()
    source = source_for(config, devices=devices)
    source.check()  # the input files against the plan, before any folder is made
    package_versions = check_sumo_versions()  # before any folder is made: the four SUMO wheels must agree
    made = not Path(out_dir).exists()
    out_dir = prepare_out_dir(out_dir)
    # the pid names the process whose run it is (sumo_attacks/run/isolation.py finds SUMO's log by it)
    work = Path(tempfile.mkdtemp(prefix=f".run-{os.getpid()}-", dir=out_dir))
    started = time.perf_counter()
    try:
        prepared = source.prepare(work)
        session = SumoSession(backend=config.backend, gui=config.gui)
        engine = AttackEngine(session, config.plan, observers=[*prepared.observers, *observers],
                              control_baseline=config.control_baseline, **prepared.engine_options)
        session.start(prepared.sumo_args)
        if config.sumo_outputs != "run":  # a sweep's run: in run.json, and the sweep says each once
            for message in prepared.warnings:  # after the start: an input SUMO refuses gets its one line alone
                logging.getLogger(type(source).__module__).warning("%s", message)
        try:
            sumo_version = session.version
            engine.attach()
            while not prepared.finished(session):
                session.step()
            step_length_s = session.step_length_s
            last_time_s = session.time_s
        finally:
            engine.remove()
            session.close()
        prepared.after_close()  # SUMO's files under their names (a user's --output-prefix), in the run's folder
        check_written(work, out_dir)  # SUMO says nothing when a full disk or `ulimit -f` cut its outputs short
        collisions_file = prepared.collisions_file
        collisions = read_collisions(collisions_file) if collisions_file.is_file() else []
        first = collisions[0].time_s if collisions else None
        measured = source.measure(work, engine, step_length_s, last_time_s, first)
        wall = time.perf_counter() - started
        summary = {
            "package": "sumo-attacks",
            "package_version": __version__,
            "sumo_version": sumo_version,
            "package_versions": package_versions,
            "backend": config.backend,
            **source.describe(engine, prepared, step_length_s, last_time_s),
            "attack": {"name": engine.attack.name, "params": _params(engine.attack)},
            "first_collision_s": first,
            "collisions": len(collisions),
            **engine.step_counts(),  # commands; steps SUMO drove itself (follow model "own")
            "wall_time_s": round(wall, 3),
            "run_config": config.to_record(),
            **({"warnings": prepared.warnings} if prepared.warnings else {}),
        }
        publish_run(out_dir, work, summary, collisions, measured, [*prepared.observers, *observers], first)
    except BaseException as exc:
        if config.sumo_outputs == "run" and (work / "sumo.log").is_file():  # a sweep's run: its folder keeps why
            os.replace(work / "sumo.log", out_dir / "sumo.log")
        shutil.rmtree(work, ignore_errors=True)
        if made and not any(out_dir.iterdir()):  # a failed run leaves no empty folder it made behind
            out_dir.rmdir()
        if isinstance(exc, OSError) and not exc.filename:  # a full disk, a file size limit: say where
            raise OSError(exc.errno, f"{exc.strerror or exc} (writing the run's outputs)", str(out_dir)) from exc
        raise
    shutil.rmtree(work, ignore_errors=True)
    return RunResult(out_dir, measured.metrics, collisions, first, tuple(measured.attacked), wall, summary,
                     targeted_metrics=measured.targeted, config=config)


def _params(attack) -> dict:
    import dataclasses

    return dataclasses.asdict(attack)


def run_settings(settings: Mapping[str, Any], out_dir: Path, source: str = "settings", field_of=None) -> RunResult:
    """One run from flat settings (`sumo_attacks.run.config.RUN_KEYS` and the rest) into out_dir.

    The api, sweeps, reproduce and beyond come here; the CLI's `run` and `api.run(isolated=True)`
    build the same RunConfig with from_settings (`rerun` reads it from run.json) and call `run` in
    a child process (run/isolation.py)."""
    return run(from_settings(settings, source, field_of), Path(out_dir))


def run_scenario(scenario, out_dir: Path, *, backend: str = "libsumo", gui: bool = False, control_baseline: bool = False,
                 extra_controllers: Sequence = (), devices=None) -> RunResult:
    """A ring Scenario as it is (tests and tools that build their own observers or devices)."""
    config = RunConfig(plan=plan_of_scenario(scenario), scenario=scenario, backend=backend, gui=gui,
                       control_baseline=control_baseline)
    return run(config, Path(out_dir), observers=extra_controllers, devices=devices)


def check_settings(settings: Mapping[str, Any], source: str = "settings", field_of=None) -> RunConfig:
    """The validation a run makes before SUMO starts (a sumocfg's own files included), without running."""
    config = from_settings(settings, source, field_of)
    source_for(config).check()
    return config


__all__ = ["RunResult", "run", "run_settings", "run_scenario", "check_settings", "ConfigError"]
