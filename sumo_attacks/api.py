"""Library entry point: run one experiment from a flat settings mapping.

The keys are the `run` command's option names (`scenario`, `powertrain`, `attack`, `targets`,
`window`, `seed`), dotted scenario fields (`simulation.duration_s`) and attack parameters by
bare name (`delay_s`). Sweeps expand into such mappings, one per run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from sumo_attacks.campaigns.beyond import BEYOND_KEYS
from sumo_attacks.commands.options import parse_ring_targets, parse_window
from sumo_attacks.core.errors import ConfigError

#: BEYOND_KEYS (`devices`, `detection`, `mitigation`: true/false) switch on SUMO's SSM and energy
#: devices, the detectors and the mitigation of docs/beyond.md
RUN_OPTION_KEYS = ("scenario", "powertrain", "attack", "targets", "window", "seed", "backend") + BEYOND_KEYS


def scenario_overrides(settings: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario-file overrides a settings mapping stands for."""
    overrides: dict[str, Any] = {}
    for key, value in settings.items():
        if key in ("scenario", "backend") or key in BEYOND_KEYS:
            continue
        if key == "powertrain":
            overrides["fleet.powertrain"] = value
        elif key == "attack":
            overrides["attack.name"] = value
        elif key == "targets":
            overrides["attack.targets"] = parse_ring_targets(value) if isinstance(value, str) else value
        elif key == "window":
            overrides["attack.window_s"] = parse_window(value) if isinstance(value, str) else value
        elif key == "seed":
            overrides["simulation.seed"] = value
        else:
            overrides[key] = value
    return overrides


def load(settings: Mapping[str, Any]):
    """The validated Scenario of a settings mapping (nothing is run)."""
    from sumo_attacks.run.scenario import load_scenario

    from sumo_attacks.sumo.session import BACKENDS

    if "scenario" not in settings:
        raise ConfigError("settings", "scenario", "missing (a bundled name such as paper-IV or a .toml path)")
    from sumo_attacks.campaigns.beyond import split_settings

    split_settings(settings)  # devices / detection / mitigation must be true or false
    if settings.get("backend", "libsumo") not in BACKENDS:
        raise ConfigError("settings", "backend", f"expected one of {', '.join(BACKENDS)}, got {settings['backend']!r}")
    return load_scenario(str(settings["scenario"]), scenario_overrides(settings))


def run(settings: Mapping[str, Any], out_dir: Path):
    """Run one experiment; returns the runner's RunResult.

    `devices = true` adds the SSM and energy columns to metrics.csv (and energy.csv),
    `detection = true` the detectors (detection.csv, detection_summary.csv), `mitigation = true`
    the mitigation (mitigation.csv; it implies detection); each absent key is false."""
    from sumo_attacks.run.runner import run_scenario

    if any(key in settings for key in BEYOND_KEYS):
        from sumo_attacks.campaigns.beyond import run_beyond_one, split_settings

        _, flags = split_settings(settings)
        if any(flags.values()):
            return run_beyond_one(settings, Path(out_dir), devices=flags.get("devices", False),
                                  detection=flags.get("detection", False), mitigate=flags.get("mitigation", False))
    scenario = load(settings)
    return run_scenario(scenario, Path(out_dir), backend=str(settings.get("backend", "libsumo")))
