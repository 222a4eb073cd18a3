"""Running the beyond-the-paper experiments: the paper's runs and the V2X attacks, each with SUMO's
SSM and emission devices and the detectors, and each attack again with mitigation.

Layout (ids as in sumo_attacks/campaigns/experiments.py, `<family>_<scenario>_<powertrain>`):

    DIR/runs/<id>/        devices + detection: metrics.csv (with the device columns), energy.csv,
                          detection.csv, detection_summary.csv, ...
    DIR/mitigated/<id>/   the same attack with mitigation (attacks only, not the baseline):
                          also mitigation.csv

`run_beyond_one(settings, out_dir, mitigate=...)` is the single-run entry point the reproduction
can call in place of `api.run` to carry the new columns.
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from sumo_attacks.campaigns.experiments import BASELINE, PAPER_FAMILIES, POWERTRAINS, SCENARIOS, Experiment, Family, make_pool

V2X_FAMILIES = (
    Family("constant-gap", "constant", (("falsify", "position"), ("gap_m", 50.0)), "Constant position (gap 50 m)", paper=False),
    Family("constant-speed", "constant", (("falsify", "speed"), ("leader_speed_mps", 30.0)), "Constant speed (30 m/s)", paper=False),
    Family("offset-gap", "offset", (("gap_offset_m", 20.0),), "Position offset (+20 m)", paper=False),
    Family("random", "random", (("falsify", "both"), ("seed", 0)), "Random position and speed", paper=False),
    Family("eventual-stop", "eventual_stop", (), "Eventual stop", paper=False),
    Family("replay-5s", "replay", (("replay_s", 5.0),), "Replay (5 s)", paper=False),
    Family("dos", "dos", (("hold", "message"),), "DoS (last message held)", paper=False),
    Family("intermittent-ba", "intermittent", (("inner", "ba"), ("on_s", 5.0), ("off_s", 5.0)), "Intermittent BA (5 s on/off)", paper=False),
)


def beyond_families() -> tuple[Family, ...]:
    return PAPER_FAMILIES + V2X_FAMILIES


def beyond_experiments(families: Sequence[str] | None = None, scenarios: Sequence[str] = SCENARIOS,
                       powertrains: Sequence[str] = POWERTRAINS) -> list[Experiment]:
    chosen = [f for f in beyond_families() if families is None or f.key in families]
    return [Experiment(f, s, p) for f in chosen for s in scenarios for p in powertrains]


#: flat-settings keys (as in a sweep's [base] or an api.run mapping) that switch these on
BEYOND_KEYS = ("devices", "detection", "mitigation")


def split_settings(settings: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, bool]]:
    """(the settings without BEYOND_KEYS, {key: bool} of those given); a non-boolean is refused."""
    from sumo_attacks.core.errors import ConfigError

    rest, flags = {}, {}
    for key, value in settings.items():
        if key in BEYOND_KEYS:
            if not isinstance(value, bool):
                raise ConfigError("settings", key, f"expected true or false, got {value!r}")
            flags[key] = value
        else:
            rest[key] = value
    return rest, flags


def run_beyond_one(settings: Mapping[str, Any], out_dir: Path, *, mitigate: bool | None = None, devices: bool | None = None,
                   detection: bool | None = None, lean_mitigation: bool = False):
    """One run from flat settings (as `api.run`), with SUMO's devices, the detectors and optionally
    the mitigation. Arguments left None take the settings' `devices` / `detection` / `mitigation`
    keys, and default to devices on, detection on, mitigation off. `lean_mitigation`: the
    mitigation's own detector on the attacked vehicles only (`mitigation_for(..., lean=True)`)."""
    from sumo_attacks.run.runner import run_settings

    rest, flags = split_settings(settings)
    mitigate = flags.get("mitigation", False) if mitigate is None else mitigate
    devices = flags.get("devices", True) if devices is None else devices
    detection = flags.get("detection", True) if detection is None else detection
    return run_settings({**rest, "devices": devices, "detection": detection, "mitigation": mitigate,
                         "lean_mitigation": lean_mitigation and mitigate}, Path(out_dir))


def from_record(scenario, record: Mapping[str, Any], source: str):
    """(Devices or None, the extra controllers) a run.json recorded (`devices`, `controllers`),
    rebuilt so that a rerun repeats the run exactly (sumo_attacks/run/rerun.py)."""
    from sumo_attacks.run.detection import DetectionObserver, detection_observer
    from sumo_attacks.detectors import build_detector
    from sumo_attacks.run.devices import Devices
    from sumo_attacks.detectors.sensor import OnboardSensor
    from sumo_attacks.core.errors import ConfigError
    from sumo_attacks.run.mitigation import Mitigation

    def observer(entry: Any, field: str) -> DetectionObserver:
        if not isinstance(entry, dict) or not isinstance(entry.get("detectors"), list) or not isinstance(entry.get("watched"), list):
            raise ConfigError(source, field, "expected an object with detectors and watched lists")
        try:
            detectors = [build_detector(d["name"], d.get("params") or {}) for d in entry["detectors"]]
        except (TypeError, KeyError):
            raise ConfigError(source, f"{field}.detectors", "expected a list of {name, params} objects") from None
        base = detection_observer(scenario, detectors)
        return DetectionObserver(detectors=base.detectors, watched=[str(v) for v in entry["watched"]], idm_for=base.idm_for,
                                 attacked=base.attacked, onset_s=base.onset_s, end_s=base.end_s, lookahead_m=base.lookahead_m)

    devices = None
    if record.get("devices") is not None:
        if not isinstance(record["devices"], dict):
            raise ConfigError(source, "devices", "expected an object")
        try:
            devices = Devices.from_record(record["devices"])
        except TypeError as exc:
            raise ConfigError(source, "devices", str(exc)) from None
    controllers = []
    for i, entry in enumerate(record.get("controllers") or []):
        field = f"controllers[{i}]"
        kind = entry.get("kind") if isinstance(entry, dict) else None
        if kind == "detection":
            controllers.append(observer(entry, field))
        elif kind == "mitigation":
            try:
                sensor = OnboardSensor(**(entry.get("sensor") or {}))
            except TypeError as exc:
                raise ConfigError(source, f"{field}.sensor", str(exc)) from None
            controllers.append(Mitigation(observer(entry.get("detection"), f"{field}.detection"), tuple(entry.get("detectors") or ()),
                                          float(entry.get("time_gap_factor", 1.5)), sensor))
        else:
            raise ConfigError(source, f"{field}.kind", f"expected detection or mitigation, got {kind!r}")
    return devices, controllers


@dataclass(frozen=True)
class BeyondRecord:
    id: str
    run_dir: str
    mitigated: bool
    first_collision_s: float | None
    wall_time_s: float
    error: str | None = None


def _run(experiment: Experiment, run_dir: str, mitigate: bool) -> BeyondRecord:
    started = time.perf_counter()
    try:
        result = run_beyond_one(experiment.settings(), Path(run_dir), mitigate=mitigate, devices=not mitigate)
    except Exception as exc:  # reported per run
        return BeyondRecord(experiment.id, run_dir, mitigate, None, time.perf_counter() - started, f"{type(exc).__name__}: {exc}")
    return BeyondRecord(experiment.id, run_dir, mitigate, result.first_collision_s, time.perf_counter() - started)


def run_beyond(out_dir: Path, experiments: Sequence[Experiment], *, workers: int = 2, mitigation: bool = True,
               progress: bool = True) -> list[BeyondRecord]:
    """Every experiment into DIR/runs/<id>/ and (attacks) mitigated into DIR/mitigated/<id>/.

    The mitigated twins run without the devices (only V_avg and collisions are compared).
    """
    from tqdm import tqdm

    out_dir = Path(out_dir)
    jobs = [(e, str(out_dir / "runs" / e.id), False) for e in experiments]
    if mitigation:
        jobs += [(e, str(out_dir / "mitigated" / e.id), True) for e in experiments if e.family.key != BASELINE.key]
    records = []
    bar = tqdm(total=len(jobs), desc="beyond", unit="run", file=sys.stderr, disable=not progress, dynamic_ncols=True)
    try:
        if workers <= 1:
            for job in jobs:
                records.append(_run(*job))
                bar.update(1)
        else:
            with make_pool(workers) as pool:
                for fut in as_completed([pool.submit(_run, *job) for job in jobs]):
                    records.append(fut.result())
                    bar.update(1)
    finally:
        bar.close()
    return sorted(records, key=lambda r: (r.mitigated, r.id))
