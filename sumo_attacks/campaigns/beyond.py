"""A ring run with SUMO's SSM and emission devices, the detectors and optionally the mitigation.

`run_beyond_one(settings, out_dir, ...)` builds such a run from flat settings; `from_record`
rebuilds its devices and controllers from a run.json (rerun). The run layer calls these
(`run_settings`, `api`, `rerun`); they move into sumo_attacks/run/ with the frozen run
description. The campaign that runs them over every attack is `run_beyond` in
sumo_attacks/campaigns/reproduce.py; its catalog is sumo_attacks/campaigns/experiments.py.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.detectors import build_detector
from sumo_attacks.detectors.sensor import OnboardSensor
from sumo_attacks.run.detection import DetectionObserver, detection_observer
from sumo_attacks.run.devices import Devices
from sumo_attacks.run.mitigation import Mitigation, mitigation_for
from sumo_attacks.run.runner import run_scenario

#: flat-settings keys (as in a sweep's [base] or an api.run mapping) that switch these on
BEYOND_KEYS = ("devices", "detection", "mitigation")


def split_settings(settings: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, bool]]:
    """(the settings without BEYOND_KEYS, {key: bool} of those given); a non-boolean is refused."""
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
    from sumo_attacks import api  # api imports this module when it loads: a real circle until this moves into run/

    rest, flags = split_settings(settings)
    mitigate = flags.get("mitigation", False) if mitigate is None else mitigate
    devices = flags.get("devices", True) if devices is None else devices
    detection = flags.get("detection", True) if detection is None else detection
    scenario = api.load(rest)
    extra = [mitigation_for(scenario, lean=lean_mitigation)] if mitigate else [detection_observer(scenario)] if detection else []
    return run_scenario(scenario, Path(out_dir), backend=str(rest.get("backend", "libsumo")),
                        extra_controllers=extra, devices=Devices() if devices else None)


def from_record(scenario, record: Mapping[str, Any], source: str):
    """(Devices or None, the extra controllers) a run.json recorded (`devices`, `controllers`),
    rebuilt so that a rerun repeats the run exactly (sumo_attacks/run/rerun.py)."""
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
