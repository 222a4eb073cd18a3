"""Scenario configuration: read a TOML scenario file, apply overrides, validate it whole, freeze it.

A scenario is checked completely before SUMO starts; every error names the file, the field and
what was expected. Overrides (`--powertrain`, `--set KEY=VALUE`, ...) make a new config; they do
not edit one in place.
"""

from __future__ import annotations

import copy
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import Phase, first_step_in  # Phase re-exported: a scenario's phases
from sumo_attacks.sumo.network import RingSpec
from sumo_attacks.core.resources import resolve_toml, scenarios_dir
from sumo_attacks.core.tomlio import load_toml, load_toml_text
from sumo_attacks.run.option_names import lookup as _lookup, option_text

log = logging.getLogger(__name__)

POWERTRAINS = ("ev", "ice")
SUMO_TIME_RESOLUTION_S = 0.001  # SUMO keeps time in whole milliseconds
#: longest simulation accepted (~116 days): keeps SUMO's --end and the ring routes' repeat count in range
MAX_DURATION_S = 1e7


@dataclass(frozen=True)
class FleetSpec:
    vehicles: int
    initial_gap_m: float
    acc_vehicles: tuple[int, ...]
    powertrain: str
    idm_scale: float = 1.0  # factor on the IDM parameters of every vType (vehicle_types.SCALED_IDM_FIELDS) [-]

    @property
    def vehicle_ids(self) -> tuple[str, ...]:
        return tuple(str(k) for k in range(1, self.vehicles + 1))


@dataclass(frozen=True)
class AttackSpec:
    name: str
    targets: tuple[str, ...]
    window_s: tuple[float, float]
    params: tuple[tuple[str, Any], ...] = ()

    @property
    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)


@dataclass(frozen=True)
class SimulationSpec:
    duration_s: float
    step_length_s: float
    seed: int
    emergency_decel_mps2: float
    speed_mode: int  # SUMO speed mode while the plug-in commands a vehicle (0: no safety checks)
    lookahead_m: float  # how far ahead SUMO searches for a leader


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    source: str
    ring: RingSpec
    fleet: FleetSpec
    attack: AttackSpec
    simulation: SimulationSpec
    phases: tuple[Phase, ...]
    raw: dict = field(repr=False, compare=False, default_factory=dict)

    def to_dict(self) -> dict:
        """The resolved configuration, as written to run.json and accepted back by `from_dict`."""
        return copy.deepcopy(self.raw)


# --------------------------------------------------------------------------- schema

_SCHEMA: dict[str, dict[str, Any]] = {
    "scenario": {"name": str, "description": str},
    "ring": {"length_m": float, "lanes": int, "lane_speed_mps": float},
    "fleet": {"vehicles": int, "initial_gap_m": float, "acc_vehicles": list, "powertrain": str, "idm_scale": float},
    "attack": {"name": str, "targets": list, "window_s": list, "params": dict},
    "simulation": {
        "duration_s": float,
        "step_length_s": float,
        "seed": int,
        "emergency_decel_mps2": float,
        "speed_mode": int,
        "lookahead_m": float,
    },
    "phases": None,  # free names -> [start_s, end_s]
}

_DEFAULTS: dict[str, dict[str, Any]] = {
    "scenario": {"description": ""},
    "ring": {"length_m": 300.0, "lanes": 1, "lane_speed_mps": 50.0},
    "fleet": {"powertrain": "ev", "idm_scale": 1.0},
    "attack": {"name": "none", "params": {}},
    "simulation": {
        "step_length_s": 0.033,
        "seed": 42,
        "emergency_decel_mps2": 9.0,
        "speed_mode": 0,
        "lookahead_m": 1000.0,
    },
}

_REQUIRED = {
    "scenario": ("name",),
    "fleet": ("vehicles", "initial_gap_m", "acc_vehicles"),
    "attack": ("targets", "window_s"),
    "simulation": ("duration_s",),
}


class _Checker:
    def __init__(self, source: str, overridden: set[str], label: str | None = None, data: dict | None = None):
        self.source = source
        self.overridden = overridden
        self.label = label or source  # `paper-IV` for a bundled scenario, else the file's path
        self.data = data or {}

    def fail(self, path: str, problem: str, *, cli_problem: str | None = None) -> ConfigError:
        """The error naming the scenario and, for a field set on the command line, the option as typed."""
        if path in self.overridden:  # the message names the option as typed; a cli_problem continues it as a sentence
            option = option_text(path, _lookup(self.data, path))
            text = f"{self.label}: {option} {cli_problem}" if cli_problem else f"{self.label}: {option}: {problem}"
            return ConfigError(self.label, path, problem, text=text)
        return ConfigError(self.label, path, problem)

    def number(self, value: Any, path: str, *, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(path, f"expected a number, got {type(value).__name__} {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(path, f"expected a finite number, got {value!r}")
        if positive and value <= 0:
            raise self.fail(path, f"expected a positive number, got {value!r}")
        if nonneg and value < 0:
            raise self.fail(path, f"expected a number >= 0, got {value!r}")
        return value

    def integer(self, value: Any, path: str, *, low: int | None = None, high: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(path, f"expected a whole number, got {type(value).__name__} {value!r}")
        if low is not None and value < low or high is not None and value > high:
            raise self.fail(path, f"expected a whole number in [{low}, {high}], got {value!r}")
        return value

    def string(self, value: Any, path: str) -> str:
        if not isinstance(value, str):
            raise self.fail(path, f"expected a string, got {type(value).__name__} {value!r}")
        return value

    def interval(self, value: Any, path: str, duration_s: float) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            raise self.fail(path, f"expected [start_s, end_s], got {value!r}")
        start = self.number(value[0], path, nonneg=True)
        end = self.number(value[1], path, nonneg=True)
        if not start < end:
            raise self.fail(path, f"expected start_s < end_s, got {value!r}")
        if end > duration_s + 1e-9:
            raise self.fail(path, f"ends at {end:g} s, after the simulation's duration_s = {duration_s:g} s",
                            cli_problem=f"ends after the run's {duration_s:g} s")
        return start, end


def _merge_defaults(data: dict) -> dict:
    merged = copy.deepcopy(data)
    for section, defaults in _DEFAULTS.items():
        table = merged.setdefault(section, {})
        if isinstance(table, dict):
            for key, value in defaults.items():
                table.setdefault(key, copy.deepcopy(value))
    return merged


def validate(data: dict, source: str, overridden: set[str] | None = None, label: str | None = None) -> Scenario:
    """Check a scenario dict whole and freeze it. Raises ConfigError naming the scenario (`label`, default
    `source`) and the field, or the command-line option for a field in `overridden`."""
    data = _merge_defaults(data)
    check = _Checker(source, overridden or set(), label, data)
    for section in data:
        if section not in _SCHEMA:
            raise check.fail(section, f"unknown section (expected one of {', '.join(_SCHEMA)})")
    for section, keys in _SCHEMA.items():
        table = data.get(section)
        if table is None:
            raise check.fail(section, "missing section")
        if not isinstance(table, dict):
            raise check.fail(section, "expected a table")
        if keys is None:
            continue
        for key in table:
            if key not in keys:
                raise check.fail(f"{section}.{key}", f"unknown key (expected one of {', '.join(keys)})")
        for key in _REQUIRED.get(section, ()):
            if key not in table:
                raise check.fail(f"{section}.{key}", "missing")

    sc, rg, fl, at, sm = (data[s] for s in ("scenario", "ring", "fleet", "attack", "simulation"))
    name = check.string(sc["name"], "scenario.name")
    if not name.strip():
        raise check.fail("scenario.name", "expected a non-empty name")
    description = check.string(sc["description"], "scenario.description")

    ring = RingSpec(
        length_m=check.number(rg["length_m"], "ring.length_m", positive=True),
        lanes=check.integer(rg["lanes"], "ring.lanes", low=1, high=8),
        lane_speed_mps=check.number(rg["lane_speed_mps"], "ring.lane_speed_mps", positive=True),
    )

    duration = check.number(sm["duration_s"], "simulation.duration_s", positive=True)
    if duration > MAX_DURATION_S:
        raise check.fail("simulation.duration_s", f"expected at most {MAX_DURATION_S:g} s, got {duration:g}")
    step = check.number(sm["step_length_s"], "simulation.step_length_s", positive=True)
    if abs(step / SUMO_TIME_RESOLUTION_S - round(step / SUMO_TIME_RESOLUTION_S)) > 1e-6:
        raise check.fail("simulation.step_length_s", f"expected whole milliseconds (SUMO's time resolution), got {step!r}")
    if step > duration:
        raise check.fail("simulation.step_length_s", f"longer than duration_s = {duration:g}")
    simulation = SimulationSpec(
        duration_s=duration,
        step_length_s=step,
        seed=check.integer(sm["seed"], "simulation.seed", low=0, high=2**31 - 1),
        emergency_decel_mps2=check.number(sm["emergency_decel_mps2"], "simulation.emergency_decel_mps2", positive=True),
        speed_mode=check.integer(sm["speed_mode"], "simulation.speed_mode", low=0, high=127),
        lookahead_m=check.number(sm["lookahead_m"], "simulation.lookahead_m", positive=True),
    )

    n = check.integer(fl["vehicles"], "fleet.vehicles", low=1, high=10_000)
    gap = check.number(fl["initial_gap_m"], "fleet.initial_gap_m", nonneg=True)
    acc = _vehicle_numbers(check, fl["acc_vehicles"], "fleet.acc_vehicles", n)
    powertrain = check.string(fl["powertrain"], "fleet.powertrain")
    if powertrain not in POWERTRAINS:
        raise check.fail("fleet.powertrain", f"expected one of {', '.join(POWERTRAINS)}, got {powertrain!r}")
    idm_scale = check.number(fl["idm_scale"], "fleet.idm_scale", positive=True)
    if not 0.5 <= idm_scale <= 2.0:
        raise check.fail("fleet.idm_scale", f"expected a factor between 0.5 and 2, got {idm_scale:g}")
    from sumo_attacks.sumo.vehicle_types import paper_vehicle_types  # lazy: keeps `sumo-attacks --help` light

    longest = max(t.length_m for t in paper_vehicle_types().values())
    if n * (gap + longest) > ring.length_m + 1e-9:
        raise check.fail(
            "fleet.initial_gap_m",
            f"{n} vehicles of {longest:g} m with {gap:g} m gaps need {n * (gap + longest):g} m, the ring has {ring.length_m:g} m",
        )
    fleet = FleetSpec(vehicles=n, initial_gap_m=gap, acc_vehicles=acc, powertrain=powertrain, idm_scale=idm_scale)

    from sumo_attacks.attacks.base import canonical_attack_name

    attack_name = canonical_attack_name(check.string(at["name"], "attack.name"))
    at["name"] = attack_name  # the registered spelling in run.json too
    targets = _vehicle_numbers(check, at["targets"], "attack.targets", n)
    if not targets and attack_name != "none":
        log.warning("%s: attack.targets is empty: the attack %r attacks no vehicle (the run is a baseline; "
                    "attack = \"none\" says so)", check.label, attack_name)
    human = [k for k in targets if k not in acc]
    if human and attack_name != "none":
        # the paper's attacks corrupt V2V data that only ACC vehicles use; a human-driven target is
        # taken over as if it were one (its IDM fed the corrupted data), which a study may want
        log.warning("%s: attack.targets %s not in fleet.acc_vehicles: the attack %r takes over a human-driven "
                    "vehicle as if it received V2V data", check.label, ", ".join(map(str, human)), attack_name)
    window = check.interval(at["window_s"], "attack.window_s", duration)
    if first_step_in(window, step) is None:  # the attack would never act: a baseline labelled as an attack
        raise check.fail("attack.window_s", f"[{window[0]:g}, {window[1]:g}] holds no simulation step (steps of "
                         f"step_length_s = {step:g} s): the attack would never act",
                         cli_problem=f"holds no simulation step (steps of {step:g} s): the attack would never act")
    params = at["params"]
    if not isinstance(params, dict):
        raise check.fail("attack.params", "expected a table of attack parameters")
    from sumo_attacks.attacks import build_attack

    try:
        built = build_attack(attack_name, params)
    except ConfigError as exc:
        field_name = "attack.name" if exc.field == "attack" else f"attack.params.{exc.field}"
        raise check.fail(field_name, exc.problem) from None
    if built.vehicles_ahead > n:
        # on the ring a leader chain deeper than the fleet goes round the loop (and costs every step)
        from sumo_attacks.attacks import parameters

        counted = [p["name"] for p in parameters(type(built)) if p["unit"] == "vehicles"]
        field_name = f"attack.params.{counted[0]}" if len(counted) == 1 else "attack.params"
        raise check.fail(field_name, f"attack {attack_name!r} would read {built.vehicles_ahead} vehicles ahead; the fleet has {n}")
    _warn_long_delay(check, built, params, window[0])
    attack = AttackSpec(
        name=attack_name,
        targets=tuple(str(k) for k in targets),
        window_s=window,
        params=tuple(sorted(params.items())),
    )

    phases = []
    for phase_name, value in data["phases"].items():
        start, end = check.interval(value, f"phases.{phase_name}", duration)
        phases.append(Phase(phase_name, start, end))
    if not phases:
        raise check.fail("phases", "expected at least one phase, e.g. during = [60.0, 90.0]")
    during = [ph for ph in phases if ph.name == "during"]
    if during and (during[0].start_s, during[0].end_s) != window:
        raise check.fail("phases.during", f"[{during[0].start_s:g}, {during[0].end_s:g}] is not the attack window "
                         f"attack.window_s = [{window[0]:g}, {window[1]:g}] (the during phase is the window: give only the "
                         "window and the phases follow it, or set both)")
    # chronological, not table order: run.json stores tables with sorted keys, and a rerun from
    # it must write metrics.csv rows in the same order
    phases.sort(key=lambda ph: (ph.start_s, ph.end_s, ph.name))

    return Scenario(
        name=name,
        description=description,
        source=source,
        ring=ring,
        fleet=fleet,
        attack=attack,
        simulation=simulation,
        phases=tuple(phases),
        raw=data,
    )


def _warn_long_delay(check: _Checker, built, params: dict, onset_s: float) -> None:
    """A delay longer than the time elapsed at the onset reaches back before the run began: say so."""
    delay = getattr(built, "delay_s", None)
    if isinstance(delay, (int, float)) and delay > onset_s:
        path = "attack.params.delay_s"
        where = option_text(path, delay) if path in check.overridden else f"{path} = {delay:g}"
        log.warning("%s: %s is longer than the %g s elapsed at the attack's onset; until %g s the attacked vehicles "
                    "receive the oldest data recorded", check.label, where, onset_s, delay)


def _vehicle_numbers(check: _Checker, value: Any, path: str, n: int) -> tuple[int, ...]:
    if not isinstance(value, list):
        raise check.fail(path, f"expected a list of vehicle numbers 1..{n}, got {value!r}")
    out = []
    for item in value:
        k = check.integer(item, path)
        if not 1 <= k <= n:
            raise check.fail(path, f"vehicle {k} does not exist (the fleet has vehicles 1..{n})")
        if k in out:
            raise check.fail(path, f"vehicle {k} is listed twice")
        out.append(k)
    return tuple(out)


# --------------------------------------------------------------------------- loading and overrides


def resolve_scenario_path(name_or_path: str) -> Path:
    """A bundled scenario name (`paper-IV`) or a path to a scenario file."""
    return resolve_toml(name_or_path, scenarios_dir(), "scenario")


def parse_value(text: str) -> Any:
    """A --set value: a TOML value (6, 0.5, true, [1, 5], "x") or, failing that, a bare string."""
    try:
        return load_toml_text(f"v = {text}", "--set")["v"]
    except ConfigError:
        return text


def apply_overrides(data: dict, overrides: dict[str, Any]) -> tuple[dict, set[str]]:
    """A new dict with `section.key` paths set; bare keys go to attack.params. Returns (dict, paths)."""
    out = copy.deepcopy(data)
    paths = set()
    for key, value in overrides.items():
        parts = key.split(".")
        if not all(part.strip() for part in parts):
            raise ConfigError("--set", key, "expected KEY=VALUE with a key such as delay_s or simulation.seed")
        if len(parts) == 1:
            parts = ["attack", "params", key]
        table = out
        for part in parts[:-1]:
            nxt = table.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise ConfigError("--set", key, f"{part} is not a table")
            table = nxt
        table[parts[-1]] = value
        paths.add(".".join(parts))
    return out, paths


def load_scenario(name_or_path: str, overrides: dict[str, Any] | None = None) -> Scenario:
    path = resolve_scenario_path(name_or_path)
    data = load_toml(path)
    original = copy.deepcopy(data)
    data, paths = apply_overrides(data, overrides or {})
    if "platoon" in data:  # a CACC platoon scenario (sumo_attacks/run/platoon.py)
        from sumo_attacks.run.platoon import validate_platoon  # lazy: keeps `sumo-attacks --help` light

        return validate_platoon(data, str(path))
    if "attack.window_s" in paths and not any(p == "phases" or p.startswith("phases.") for p in paths):
        data = phases_following_window(original, data)
    folder = scenarios_dir()
    bundled = folder is not None and path.parent.resolve() == folder.resolve() and Path(name_or_path).suffix != ".toml"
    return validate(data, str(path), paths, label=path.stem if bundled else None)


def phases_following_window(original: dict, data: dict) -> dict:
    """A new window moves the phases with it: `during` becomes the window, `pre` and `post` keep
    their lengths before and after it (cut at 0 and at the run's end, dropped when empty). Only
    when the file's own `during` phase was its window; otherwise the phases are the file's."""
    phases = original.get("phases")
    window = original.get("attack", {}).get("window_s")
    new = data.get("attack", {}).get("window_s")
    if not (isinstance(phases, dict) and phases.get("during") == window and isinstance(new, list) and len(new) == 2):
        return data
    try:
        start, end = float(new[0]), float(new[1])
        duration = float(data.get("simulation", {}).get("duration_s", end))
        pre_len = float(window[0]) - float(phases["pre"][0]) if "pre" in phases else 0.0
        post_len = float(phases["post"][1]) - float(window[1]) if "post" in phases else 0.0
    except (TypeError, ValueError, KeyError, IndexError):
        return data  # malformed: validation names the field
    out = copy.deepcopy(data)
    moved: dict[str, list[float]] = {}
    if "pre" in phases and max(0.0, start - pre_len) < start:
        moved["pre"] = [max(0.0, start - pre_len), start]
    moved["during"] = [start, end]
    if "post" in phases and end < min(duration, end + post_len):
        moved["post"] = [end, min(duration, end + post_len)]
    out["phases"] = {**{k: v for k, v in phases.items() if k not in ("pre", "during", "post")}, **moved}
    return out


def from_dict(data: dict, source: str = "run.json") -> Scenario:
    if "platoon" in data:
        from sumo_attacks.run.platoon import validate_platoon  # lazy: keeps `sumo-attacks --help` light

        return validate_platoon(data, source)
    return validate(data, source)
