"""Run an attack on a user's own SUMO configuration, unchanged, and measure it.

SUMO is started with `-c FILE` and the user's files as they are (nets, routes, vTypes, step
length, the configuration's own outputs), plus only the plug-in's own outputs written into the
output folder, plus whatever the user passes after `--` (last, so it wins). The attack
controller takes over the targeted vehicles (`sumo_attacks.core.targets`) while the schedule's
windows are open (`sumo_attacks.core.schedule`), reading them through subscriptions only.

Outputs in --out: fcd.xml (unless --no-fcd), collisions.csv (SUMO's collision output, one row per
collider-victim pair), metrics.csv (per phase, over the targeted vehicles and over all vehicles),
run.json (written last; `attacked` = the vehicles actually taken over).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from sumo_attacks import __version__
from sumo_attacks.attacks import build_attack
from sumo_attacks.run.scenario import Phase
from sumo_attacks.run.controller import AttackController
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.sumo.fcd import FCD_ATTRIBUTES, read_collisions
from sumo_attacks.core.idm import IdmParams
from sumo_attacks.run.metrics import PhaseAccumulator, PhaseMetrics
from sumo_attacks.run.outputs import prepare_out_dir, collisions_csv, csv_text, json_text, move_atomic, write_text_atomic
from sumo_attacks.run.runner import RunResult
from sumo_attacks.core.schedule import Schedule, check_within
from sumo_attacks.sumo.session import SumoSession
from sumo_attacks.sumo.sumocfg import SumoConfig, read_sumocfg
from sumo_attacks.core.targets import TargetSelector, TargetSpec, parse_targets

log = logging.getLogger(__name__)

FCD_SCOPES = ("all", "attacked", "none")
METRICS_COLUMNS = ("group", "phase", "start_s", "end_s", "v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s", "vehicles", "valid")


@dataclass(frozen=True)
class SumocfgResult(RunResult):
    targeted_metrics: list = field(default_factory=list)  # PhaseMetrics over the targeted vehicles


class _WindowsPhase:
    """The `during` phase: the union of the schedule's windows (a Phase-like for PhaseAccumulator)."""

    def __init__(self, schedule: Schedule):
        self.name = "during"
        self.start_s = schedule.first_start_s
        self.end_s = schedule.last_end_s
        self._schedule = schedule

    def contains(self, time_s: float) -> bool:
        return self._schedule.active(time_s)


def phases_for(schedule: Schedule, begin_s: float, end_s: float) -> list:
    """pre = [begin, first window), during = the window(s), post = [last window end, end]."""
    return [
        Phase("pre", begin_s, schedule.first_start_s),
        _WindowsPhase(schedule),
        Phase("post", schedule.last_end_s, end_s),
    ]


def _extra_option(args: Sequence[str], name: str) -> str | None:
    for i, a in enumerate(args):
        if a == f"--{name}" and i + 1 < len(args):
            return args[i + 1]
        if a.startswith(f"--{name}="):
            return a.split("=", 1)[1]
    return None


def sumo_arguments(cfg: SumoConfig, work: Path, *, fcd_scope: str, fcd_ids: list[str] | None, lookahead_m: float,
                   seed: int | None, collision_file: Path | None, extra: Sequence[str], fcd_radius_m: float = 0.0) -> list[str]:
    args = ["-c", str(cfg.path)]
    if collision_file is None:
        args += ["--collision-output", str(work / "collisions.xml")]
    if "no-step-log" not in cfg.options:
        args += ["--no-step-log", "true"]
    if fcd_scope != "none":
        args += [
            "--fcd-output", str(work / "fcd.xml"),
            "--fcd-output.attributes", ",".join(FCD_ATTRIBUTES),
            "--fcd-output.max-leader-distance", f"{lookahead_m:g}",
        ]
        if fcd_scope == "attacked":
            # SUMO-native filtering: only the named vehicles carry the fcd device (each row also
            # carries its leader's id, gap and speed); a radius adds every vehicle around them
            args += ["--device.fcd.explicit", ",".join(fcd_ids or []) or "__none__"]
            if fcd_radius_m > 0:
                args += ["--device.fcd.radius", f"{fcd_radius_m:g}"]
    if seed is not None:
        args += ["--seed", str(seed)]
    return args + list(extra)


def run_sumocfg(
    sumocfg: Path,
    out_dir: Path,
    *,
    attack: str = "none",
    params: dict | None = None,
    targets: str | TargetSpec,
    schedule: Schedule,
    seed: int | None = None,
    backend: str = "libsumo",
    gui: bool = False,
    fcd_scope: str = "all",
    fcd_radius_m: float = 0.0,
    sumo_args: Sequence[str] = (),
    lookahead_m: float = 1000.0,
    speed_mode: int = 0,
    control_baseline: bool = False,
) -> SumocfgResult:
    """Run the user's configuration with the attack on the targets during the schedule's windows."""
    if fcd_scope not in FCD_SCOPES:
        raise ConfigError("--fcd-scope", fcd_scope, f"expected one of {', '.join(FCD_SCOPES)}")
    if not (math.isfinite(fcd_radius_m) and fcd_radius_m >= 0):
        raise ConfigError("--fcd-radius", f"{fcd_radius_m:g}", "expected a distance >= 0 in m")
    sumo_args = list(sumo_args)
    cfg = read_sumocfg(Path(sumocfg), sumo_args)
    source = str(sumocfg)
    spec = parse_targets(targets, seed or 0) if isinstance(targets, str) else targets.with_seed(seed or 0)
    if spec.type_id is not None and spec.type_id in cfg.distributions:
        raise ConfigError("--targets", spec.text, f"{spec.type_id!r} is a vTypeDistribution in {source}: name one of its vTypes")
    determinable = bool(cfg.known_ids.vehicles or cfg.known_ids.flows)
    spec.validate(cfg.type_ids, cfg.known_ids if determinable else None, source)
    end_source = "-- --end" if _extra_option(sumo_args, "end") is not None else f"{source} end"
    check_within(schedule, cfg.begin_s, cfg.end_s, end_source)
    attack_obj = build_attack(attack, dict(params or {}))

    out_dir = prepare_out_dir(out_dir)
    work = Path(tempfile.mkdtemp(prefix=".run-", dir=out_dir))
    started = time.perf_counter()
    try:
        user_collisions = _extra_option(sumo_args, "collision-output")
        collision_file = (Path.cwd() / user_collisions) if user_collisions else cfg.output_path("collision-output")
        fcd_ids = None
        if fcd_scope == "attacked":
            fcd_ids = cfg.candidate_ids(
                lambda vid, type_id: (spec.ids is None or vid in spec.ids) and spec.drawn(vid) and _may_have_type(spec, type_id, cfg)
            )
            if fcd_ids is None:
                log.warning("--fcd-scope attacked: the vehicles of %s cannot be listed in advance; writing FCD for all", source)
                fcd_scope = "all"
        args = sumo_arguments(cfg, work, fcd_scope=fcd_scope, fcd_ids=fcd_ids, lookahead_m=lookahead_m, seed=seed,
                              collision_file=collision_file, extra=sumo_args, fcd_radius_m=fcd_radius_m)
        selector = TargetSelector(spec)
        session = SumoSession(backend=backend, gui=gui)
        params_cache: dict[str, dict] = {}

        def car_following(vid: str) -> dict:
            got = params_cache.get(vid)
            if got is None:
                got = params_cache[vid] = session.idm_parameters(vid)
                if not math.isfinite(got["delta"]):
                    got["delta"] = cfg.delta_of(session.vehicle_type(vid))
            return got

        def idm_for(vid: str) -> IdmParams:
            p = car_following(vid)
            return IdmParams(p["accel_mps2"], p["decel_mps2"], p["delta"], p["min_gap_m"], p["tau_s"], p["max_speed_mps"])

        controller = None
        if attack != "none" or control_baseline:
            controller = AttackController(
                attack=attack_obj, targets=(), schedule=schedule, idm_for=idm_for, speed_mode=speed_mode,
                lookahead_m=lookahead_m, select=selector, emergency_decel_for=lambda vid: car_following(vid)["emergency_decel_mps2"],
            )
        session.start(args)
        try:
            sumo_version = session.version
            end = cfg.end_s
            while True:
                if end is not None and session.time_s >= end - 1e-9:
                    break
                if session.expected_vehicles() <= 0 and session.time_s > cfg.begin_s:
                    break  # all vehicles have left and none is still to come, as plain sumo ends
                session.step()
                if controller is not None:
                    controller.after_step(session)
                else:
                    for vid in session.departed_ids():
                        selector(vid, session)
            step_length_s = session.step_length_s
            last_time_s = session.time_s
        finally:
            session.close()
        if not selector.matched:
            raise ConfigError("--targets", spec.text, f"matched no vehicle of {source} during the run")
        attacked = tuple(sorted(controller.attacked_ever)) if controller is not None else ()
        coll_path = collision_file or work / "collisions.xml"
        collisions = read_collisions(coll_path) if coll_path.is_file() else []
        first = collisions[0].time_s if collisions else None
        phases = phases_for(schedule, cfg.begin_s, last_time_s + step_length_s)
        all_metrics: list[PhaseMetrics] = []
        targeted: list[PhaseMetrics] = []
        if fcd_scope != "none":
            # over the targeted vehicles (the spec's draw, the same with and without an attack, so an
            # attacked run and its baseline compare like with like); `attacked` is a subset of them
            all_metrics, targeted = _metrics(work / "fcd.xml", phases, selector.matched, first, fcd_scope == "all")
        wall = time.perf_counter() - started
        summary = {
            "package": "sumo-attacks",
            "package_version": __version__,
            "sumo_version": sumo_version,
            "backend": backend,
            "gui": gui,
            "sumocfg": str(cfg.path),
            "sumo_args": args,
            "extra_sumo_args": sumo_args,
            "seed": seed,
            "step_length_s": step_length_s,
            "end_s": last_time_s,
            "attack": {"name": attack_obj.name, "params": dataclasses.asdict(attack_obj)},
            "targets": spec.text,
            "targeted": sorted(selector.matched),
            "attacked": list(attacked),
            "windows_s": [list(w) for w in schedule.windows],
            "fcd_scope": fcd_scope,
            "fcd_radius_m": fcd_radius_m if fcd_scope == "attacked" else None,
            "lookahead_m": lookahead_m,
            "first_collision_s": first,
            "collisions": len(collisions),
            "wall_time_s": round(wall, 3),
        }
        (out_dir / "run.json").unlink(missing_ok=True)
        if fcd_scope != "none":
            move_atomic(work / "fcd.xml", out_dir / "fcd.xml")
        write_text_atomic(out_dir / "collisions.csv", collisions_csv(collisions))
        if fcd_scope != "none":
            rows = [dict(m.row(), group="targeted", vehicles=m.vehicles) for m in targeted]
            rows += [dict(m.row(), group="all", vehicles=m.vehicles) for m in all_metrics]
            write_text_atomic(out_dir / "metrics.csv", csv_text(METRICS_COLUMNS, rows))
        write_text_atomic(out_dir / "run.json", json_text(summary))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return SumocfgResult(out_dir, all_metrics, collisions, first, attacked, wall, summary, targeted_metrics=targeted)


def _may_have_type(spec: TargetSpec, written_type: str, cfg: SumoConfig) -> bool:
    """Whether a vehicle written with this type can be of the spec's type (distributions: maybe)."""
    if spec.type_id is None or written_type == spec.type_id:
        return True
    return written_type in cfg.distributions


def _metrics(fcd: Path, phases, attacked: Sequence[str], first: float | None, with_all: bool):
    from sumo_attacks.sumo.fcd import iter_fcd

    everyone = PhaseAccumulator(phases) if with_all else None
    targeted = PhaseAccumulator(phases, attacked)
    for sample in iter_fcd(fcd):
        targeted.add(sample.time_s, sample.vehicle_id, sample.speed_mps, sample.gap_m)
        if everyone is not None:
            everyone.add(sample.time_s, sample.vehicle_id, sample.speed_mps, sample.gap_m)
    return (everyone.result(first) if everyone else []), targeted.result(first)
