"""Settings of a run on a user's .sumocfg (the `sumocfg` key of a sweep or of `run_settings`):
checked without starting SUMO, and turned into `sumocfg_runner.run_sumocfg`'s arguments.

Settings validation moves to sumo_attacks/run/config.py with the frozen run description; until
then this is the one place that reads sumocfg settings.
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path
from typing import Any, Mapping

from sumo_attacks.api import RUN_OPTION_KEYS
from sumo_attacks.attacks import build_attack
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import check_within, parse_schedule
from sumo_attacks.core.targets import parse_targets
from sumo_attacks.sumo.sumocfg import read_sumocfg

SUMOCFG_KEY = "sumocfg"
# settings of a run on a user's .sumocfg besides sumocfg, attack, targets, window, seed, backend
SUMOCFG_ONLY_KEYS = ("intermittent", "random_onset", "fcd_scope", "lookahead_m", "sumo_args")

SUMOCFG_NEEDS = "sumocfg sweeps need sumo_attacks.run.sumocfg_runner (the --sumocfg runs), which this installation does not have"


def _sumocfg_runner():
    # looked up when used: an installation may leave the --sumocfg runs out (SUMOCFG_NEEDS)
    if importlib.util.find_spec("sumo_attacks.run.sumocfg_runner") is None:
        return None
    return importlib.import_module("sumo_attacks.run.sumocfg_runner")


def sumocfg_call(settings: Mapping[str, Any], source: str = "sweep", field_of=None):
    """(sumocfg path, keyword arguments of sumocfg_runner.run_sumocfg) for a sumocfg run's settings."""
    field_of = field_of or (lambda key: key)
    for key in settings:
        if "." in key:
            raise ConfigError(source, field_of(key), "scenario fields do not apply to a sumocfg run (SUMO options go in sumo_args)")
        if key in ("scenario", "powertrain", "devices", "detection", "mitigation"):
            raise ConfigError(source, field_of(key), "only for the ring scenarios, not with sumocfg")
    for key in ("targets", "window"):
        if key not in settings:
            raise ConfigError(source, field_of(key), f"required with sumocfg (e.g. {'fraction:0.05' if key == 'targets' else '60:90'})")
    path = Path(str(settings[SUMOCFG_KEY]))
    if not path.is_file():
        raise ConfigError(source, field_of(SUMOCFG_KEY), f"sumocfg file not found: {path}")
    window = settings["window"]
    window = f"{window[0]}:{window[1]}" if isinstance(window, list) and len(window) == 2 else str(window)
    seed = settings.get("seed")
    known = set(RUN_OPTION_KEYS) | {SUMOCFG_KEY} | set(SUMOCFG_ONLY_KEYS)
    params = {k: v for k, v in settings.items() if k not in known}
    sumo_args = settings.get("sumo_args", [])
    if not isinstance(sumo_args, list) or not all(isinstance(a, str) for a in sumo_args):
        raise ConfigError(source, field_of("sumo_args"), f"expected a list of SUMO options as strings, got {sumo_args!r}")
    kwargs = {
        "attack": str(settings.get("attack", "none")),
        "params": params,
        "targets": parse_targets(str(settings["targets"]), seed or 0),
        "schedule": parse_schedule(window, settings.get("intermittent"), settings.get("random_onset"), seed or 0),
        "seed": seed,
        "backend": str(settings.get("backend", "libsumo")),
        "fcd_scope": str(settings.get("fcd_scope", "all")),
        "sumo_args": sumo_args,
        "lookahead_m": float(settings.get("lookahead_m", 1000.0)),
    }
    return path, kwargs


def check_sumocfg(settings: Mapping[str, Any], source: str = "sweep", field_of=None) -> None:
    """The checks `run_sumocfg` makes before starting SUMO, without starting it."""
    field_of = field_of or (lambda key: key)
    if _sumocfg_runner() is None:
        raise ConfigError(source, field_of(SUMOCFG_KEY), SUMOCFG_NEEDS)
    path, kw = sumocfg_call(settings, source, field_of)
    cfg = read_sumocfg(path, kw["sumo_args"])
    spec = kw["targets"]
    determinable = bool(cfg.known_ids.vehicles or cfg.known_ids.flows)
    spec.validate(cfg.type_ids, cfg.known_ids if determinable else None, str(path))
    check_within(kw["schedule"], cfg.begin_s, cfg.end_s, str(path))
    build_attack(kw["attack"], kw["params"])


def run_sumocfg(settings: Mapping[str, Any], out_dir: Path):
    """One run of a user's .sumocfg (the `sumocfg` key of a sweep) into out_dir."""
    runner = _sumocfg_runner()
    if runner is None:
        raise ConfigError("sweep", SUMOCFG_KEY, SUMOCFG_NEEDS)
    path, kwargs = sumocfg_call(settings)
    return runner.run_sumocfg(path, out_dir, **kwargs)
