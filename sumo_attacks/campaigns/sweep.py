"""Sweep files: read SWEEP.toml, validate it whole, expand it into runs with stable ids.

A sweep file has a `[base]` table (one run's flat settings, the keys of `api.run`), a `[grid]`
table (setting -> list of values; the runs are the Cartesian product), an optional `[sample]`
table (n points drawn with a seed from ranges or choices, crossed with the grid) and an optional
`[output]` table. Settings-level keys `acc_penetration_pct`, `attacked_count` and
`attacked_fraction` draw a ring's ACC vehicles and attack targets from the run's seed before the
run (market-penetration studies). Everything is checked, every run's scenario included, before
anything runs; errors name the sweep file and the field.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import math
import random
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from sumo_attacks.run.config import RUN_KEYS as RUN_OPTION_KEYS
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.tomlio import load_toml

log = logging.getLogger(__name__)

PENETRATION_KEYS = ("acc_penetration_pct", "attacked_count", "attacked_fraction")
SUMOCFG_KEY = "sumocfg"
# settings of a run on a user's .sumocfg besides sumocfg, attack, targets, window, seed, backend
SUMOCFG_ONLY_KEYS = ("intermittent", "random_onset", "fcd_scope", "lookahead_m", "sumo_args")
SETTINGS_KEYS = RUN_OPTION_KEYS + (SUMOCFG_KEY,) + PENETRATION_KEYS + SUMOCFG_ONLY_KEYS
TABLES = ("sweep", "base", "grid", "sample", "output")
FCD_MODES = ("keep", "gzip", "drop")
MAX_SAMPLES = 1_000_000  # runs a [sample] table may ask for (a larger n is a typo, not a study)
RUN_ID_HASH_CHARS = 10  # hex digits of sha256 in a run id: 40 bits, collisions negligible per sweep
RUN_ID_READABLE_CHARS = 80
# swept keys shown first in a run id, in this order; the rest follow by name (not file order,
# so reordering a sweep file keeps its run ids)
_ID_PRIORITY = ("scenario", SUMOCFG_KEY, "powertrain", "attack")
# settings whose value is an id list or interval: a grid entry is then a list of such values
_LIST_VALUED = ("targets", "window", "fleet.acc_vehicles", "attack.targets", "attack.window_s")
_RUNNER_FIELDS = {  # scenario field a run option overrides -> the option's name in a sweep file
    "fleet.powertrain": "powertrain",
    "attack.name": "attack",
    "attack.targets": "targets",
    "attack.window_s": "window",
    "simulation.seed": "seed",
}


@dataclass(frozen=True)
class SampleParam:
    """One sampled setting: uniform in [low, high] (integers if `integer`) or one of `choices`."""

    name: str
    low: float | None = None
    high: float | None = None
    integer: bool = False
    choices: tuple[Any, ...] = ()

    def draw(self, rng: random.Random) -> Any:
        if self.choices:
            return self.choices[rng.randrange(len(self.choices))]
        if self.integer:
            return rng.randint(int(self.low), int(self.high))
        return round(rng.uniform(self.low, self.high), 6)


@dataclass(frozen=True)
class SampleSpec:
    n: int
    seed: int
    params: tuple[SampleParam, ...]

    def points(self) -> list[dict[str, Any]]:
        """The n sampled points, the same for the same seed (parameters drawn in name order)."""
        rng = random.Random(self.seed)
        ordered = sorted(self.params, key=lambda p: p.name)
        return [{p.name: p.draw(rng) for p in ordered} for _ in range(self.n)]


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its id, its settings as the sweep gives them, and which keys vary."""

    run_id: str
    settings: dict[str, Any]
    swept: tuple[str, ...]

    def resolved(self, source: str = "sweep") -> dict[str, Any]:
        """The settings `api.run` receives (penetration keys turned into vehicle lists)."""
        return resolve_settings(self.settings, source)


@dataclass(frozen=True)
class Sweep:
    source: str
    name: str
    base: dict[str, Any]
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    sample: SampleSpec | None = None
    fcd: str = "keep"
    origin: dict[str, str] = field(default_factory=dict)  # setting -> table it came from

    @property
    def swept(self) -> tuple[str, ...]:
        keys = [k for k, _ in self.grid] + ([p.name for p in self.sample.params] if self.sample else [])
        return tuple(sorted(keys, key=lambda k: (_ID_PRIORITY.index(k) if k in _ID_PRIORITY else len(_ID_PRIORITY), k)))

    def expand(self) -> list[RunSpec]:
        """Every run: the grid's product crossed with the sample's points, on top of [base]."""
        names = [k for k, _ in self.grid]
        combos = list(itertools.product(*(values for _, values in self.grid))) if self.grid else [()]
        points = self.sample.points() if self.sample else [{}]
        swept = self.swept
        runs: dict[str, RunSpec] = {}
        repeats = 0
        for combo in combos:
            for point in points:
                settings = {**self.base, **dict(zip(names, combo)), **point}
                rid = run_id(settings, swept)
                if rid in runs:  # only a sample can repeat a run (grid values are distinct)
                    repeats += 1
                    continue
                runs[rid] = RunSpec(rid, settings, swept)
        if repeats:
            log.warning("%s: %d sampled points repeat an earlier run; each run is done once", self.source, repeats)
        return list(runs.values())

    def runs(self) -> list[RunSpec]:
        """The expanded runs, each validated (scenario loaded and checked; nothing is run)."""
        runs = self.expand()
        for run in runs:
            self._check_run(run)
        return runs

    def _check_run(self, run: RunSpec) -> None:
        from sumo_attacks import api

        try:
            resolved = resolve_settings(run.settings, self.source, self.field_of)
            if SUMOCFG_KEY in resolved:
                check_sumocfg(resolved, self.source, self.field_of)
            else:
                api.load(resolved)
        except ConfigError as exc:
            if exc.source == self.source:
                raise
            option = exc.source[2:].replace("-", "_") if exc.source.startswith("--") else None
            candidates = [k for k in (option, _setting_of(exc.field), exc.field) if k and k in self.origin]
            origin = exc.source.replace(" (overridden on the command line)", "")
            inner = f"{origin}: {exc.field}" if exc.field else origin
            if candidates:
                where = self.field_of(candidates[0])
                problem = f"{exc.problem} (run {run.run_id}; from {inner})"
            else:  # the scenario (or sumocfg) file itself is at fault
                where = self.field_of(SUMOCFG_KEY if SUMOCFG_KEY in self.origin else "scenario")
                problem = f"{inner}: {exc.problem} (run {run.run_id})"
            raise ConfigError(self.source, where, problem) from None

    def field_of(self, key: str) -> str:
        """`grid.delay_s`: where a setting is given in the sweep file."""
        return f"{self.origin.get(key, 'base')}.{key}"


# --------------------------------------------------------------------------- run ids


def _canonical(value: Any) -> Any:
    """Settings as hashed: 6 and 6.0 are the same run; tuples are lists."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    return str(value)


def settings_hash(settings: Mapping[str, Any]) -> str:
    text = json.dumps(_canonical(dict(settings)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:RUN_ID_HASH_CHARS]


def _value_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "+".join(_value_text(v) for v in value)
    return str(value)


def _slug(key: str, value: Any) -> str:
    if key in ("scenario", SUMOCFG_KEY) and isinstance(value, str):
        text = Path(value).stem if ("/" in value or value.endswith((".toml", ".sumocfg"))) else value
    elif key in ("powertrain", "attack"):
        text = _value_text(value)
    else:
        text = f"{key.split('.')[-1]}-{_value_text(value)}"
    return re.sub(r"[^A-Za-z0-9._+-]+", "-", text).strip("-_")


def run_id(settings: Mapping[str, Any], swept: tuple[str, ...] = ()) -> str:
    """`paper-IV_ev_dpda_delay_s-6.5__3f9c0a1b2d`: swept values to read, a hash of all settings.

    The hash covers every setting (not only the swept ones), so the same settings always give
    the same id and different settings different ids, whatever the sweep file looks like.
    """
    readable = "_".join(_slug(k, settings[k]) for k in swept if k in settings)[:RUN_ID_READABLE_CHARS].strip("_-")
    digest = settings_hash(settings)
    return f"{readable}__{digest}" if readable else digest


# --------------------------------------------------------------------------- penetration


def round_half_up(x: float) -> int:
    return int(math.floor(x + 0.5))


def draw_fleet(
    vehicles: int,
    seed: int,
    acc_penetration_pct: float | None = None,
    acc_vehicles: tuple[int, ...] = (),
    attacked_count: int | None = None,
    attacked_fraction: float | None = None,
) -> tuple[list[int], list[int]]:
    """(ACC vehicles, attacked vehicles) on a ring of vehicles 1..N, drawn from `seed`.

    With a penetration, round(pct/100 * N) vehicles (at least one) are ACC, placed at random;
    without one the given `acc_vehicles` stay. The attacked vehicles are drawn among the ACC ones:
    `attacked_count` of them (at most all) or round(fraction * ACC count) (at least one).
    """
    rng = random.Random(f"sumo-attacks/penetration/{seed}")
    if acc_penetration_pct is not None:
        n_acc = min(vehicles, max(1, round_half_up(acc_penetration_pct / 100.0 * vehicles)))
        acc = sorted(rng.sample(range(1, vehicles + 1), n_acc))
    else:
        acc = sorted(acc_vehicles)
    if attacked_count is not None:
        k = min(attacked_count, len(acc))
    elif attacked_fraction is not None:
        k = min(len(acc), max(1, round_half_up(attacked_fraction * len(acc))))
    else:
        return acc, []
    return acc, sorted(rng.sample(acc, k))


def _check_penetration(settings: Mapping[str, Any], source: str, field_of) -> None:
    pct = settings.get("acc_penetration_pct")
    if pct is not None and (isinstance(pct, bool) or not isinstance(pct, (int, float)) or not 0 < pct <= 100):
        raise ConfigError(source, field_of("acc_penetration_pct"), f"expected a percentage in (0, 100], got {pct!r}")
    count = settings.get("attacked_count")
    if count is not None and (isinstance(count, bool) or not isinstance(count, int) or count < 1):
        raise ConfigError(source, field_of("attacked_count"), f"expected a whole number >= 1, got {count!r}")
    frac = settings.get("attacked_fraction")
    if frac is not None and (isinstance(frac, bool) or not isinstance(frac, (int, float)) or not 0 < frac <= 1):
        raise ConfigError(source, field_of("attacked_fraction"), f"expected a fraction in (0, 1], got {frac!r}")
    if count is not None and frac is not None:
        raise ConfigError(source, field_of("attacked_fraction"), "give attacked_count or attacked_fraction, not both")
    if pct is not None and "fleet.acc_vehicles" in settings:
        raise ConfigError(source, field_of("acc_penetration_pct"), "draws fleet.acc_vehicles: do not set both")
    if (count is not None or frac is not None) and ("targets" in settings or "attack.targets" in settings):
        name = "attacked_count" if count is not None else "attacked_fraction"
        raise ConfigError(source, field_of(name), "draws the attack targets: do not set targets as well")
    if any(k in settings for k in PENETRATION_KEYS) and SUMOCFG_KEY in settings:
        raise ConfigError(source, field_of(SUMOCFG_KEY), "acc_penetration_pct / attacked_* draw vehicles of a ring scenario, not of a sumocfg")


def resolve_settings(settings: Mapping[str, Any], source: str = "sweep", field_of=None) -> dict[str, Any]:
    """Settings for `api.run`: penetration keys replaced by the drawn `fleet.acc_vehicles` and `targets`."""
    field_of = field_of or (lambda key: key)
    if not any(k in settings for k in PENETRATION_KEYS):
        return dict(settings)
    _check_penetration(settings, source, field_of)
    from sumo_attacks import api

    plain = {k: v for k, v in settings.items() if k not in PENETRATION_KEYS}
    scenario = api.load(plain).scenario
    acc, attacked = draw_fleet(
        scenario.fleet.vehicles,
        scenario.simulation.seed,
        acc_penetration_pct=settings.get("acc_penetration_pct"),
        acc_vehicles=scenario.fleet.acc_vehicles,
        attacked_count=settings.get("attacked_count"),
        attacked_fraction=settings.get("attacked_fraction"),
    )
    out = dict(plain)
    out["fleet.acc_vehicles"] = acc
    if attacked:
        out["targets"] = attacked
    return out


# --------------------------------------------------------------------------- sumocfg

SUMOCFG_NEEDS = "sumocfg sweeps need sumo_attacks.run.sumocfg_runner (the --sumocfg runs), which this installation does not have"


def _sumocfg_runner():
    from sumo_attacks.run import runner

    return runner


def sumocfg_call(settings: Mapping[str, Any], source: str = "sweep", field_of=None):
    """(sumocfg path, keyword arguments of sumocfg_runner.run_sumocfg) for a sumocfg run's settings."""
    from sumo_attacks.core.schedule import parse_schedule
    from sumo_attacks.core.targets import parse_targets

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
    from sumo_attacks.attacks import build_attack
    from sumo_attacks.core.schedule import check_within
    from sumo_attacks.sumo.sumocfg import read_sumocfg

    path, kw = sumocfg_call(settings, source, field_of)
    cfg = read_sumocfg(path, kw["sumo_args"])
    spec = kw["targets"]
    determinable = bool(cfg.known_ids.vehicles or cfg.known_ids.flows)
    spec.validate(cfg.type_ids, cfg.known_ids if determinable else None, str(path))
    check_within(kw["schedule"], cfg.begin_s, cfg.end_s, str(path))
    build_attack(kw["attack"], kw["params"])


def run_sumocfg(settings: Mapping[str, Any], out_dir: Path):
    """One run of a user's .sumocfg (the `sumocfg` key of a sweep) into out_dir."""
    from sumo_attacks.run.runner import run_settings

    return run_settings(settings, out_dir)


# --------------------------------------------------------------------------- loading


def _setting_of(scenario_field: str) -> str | None:
    """The sweep setting a scenario-file field error is about (attack.params.delay_s -> delay_s)."""
    if scenario_field.startswith("attack.params."):
        return scenario_field.split(".", 2)[2]
    return _RUNNER_FIELDS.get(scenario_field, scenario_field or None)


def _known_setting(key: str) -> bool:
    if key in SETTINGS_KEYS:
        return True
    if "." in key:
        return True  # a scenario field; the scenario's own validation checks it per run
    from sumo_attacks.attacks import parameters, registered

    return any(p["name"] == key for cls in registered().values() for p in parameters(cls))


def _check_key(source: str, table: str, key: str) -> None:
    if not _known_setting(key):
        raise ConfigError(
            source,
            f"{table}.{key}",
            "unknown setting (expected a run option such as scenario, attack, powertrain, targets, window, seed, "
            "a dotted scenario field such as simulation.duration_s, or a parameter of a registered attack such as delay_s)",
        )


def _check_value(source: str, path: str, value: Any) -> None:
    if isinstance(value, dict):
        raise ConfigError(source, path, f"expected a value (number, string, boolean or list), got a table {value!r}")


def _parse_sample(source: str, table: Any, origin: dict[str, str]) -> SampleSpec:
    if not isinstance(table, dict):
        raise ConfigError(source, "sample", "expected a table with n, seed and [sample.params]")
    for key in table:
        if key not in ("n", "seed", "params"):
            raise ConfigError(source, f"sample.{key}", "unknown key (expected n, seed, params)")
    n = table.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_SAMPLES:
        raise ConfigError(source, "sample.n", f"expected a whole number of samples from 1 to {MAX_SAMPLES}, got {n!r}")
    seed = table.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(source, "sample.seed", f"expected a whole number >= 0 (the sampling seed), got {seed!r}")
    params_table = table.get("params")
    if not isinstance(params_table, dict) or not params_table:
        raise ConfigError(source, "sample.params", "expected a table: NAME = { low = .., high = .. } or NAME = { choices = [..] }")
    params = []
    for name, spec in params_table.items():
        path = f"sample.params.{name}"
        _check_key(source, "sample.params", name)
        if name in origin:
            raise ConfigError(source, path, f"also set in [{origin[name]}]")
        if not isinstance(spec, dict):
            raise ConfigError(source, path, "expected { low = .., high = .. } or { choices = [..] }")
        extra = set(spec) - {"low", "high", "integer", "choices"}
        if extra:
            raise ConfigError(source, f"{path}.{sorted(extra)[0]}", "unknown key (expected low, high, integer or choices)")
        if "choices" in spec:
            if set(spec) != {"choices"}:
                raise ConfigError(source, path, "give either choices or low/high, not both")
            choices = spec["choices"]
            if not isinstance(choices, list) or not choices:
                raise ConfigError(source, f"{path}.choices", f"expected a non-empty list, got {choices!r}")
            for c in choices:
                _check_value(source, f"{path}.choices", c)
            params.append(SampleParam(name, choices=tuple(choices)))
        else:
            for bound in ("low", "high"):
                b = spec.get(bound)
                if isinstance(b, bool) or not isinstance(b, (int, float)) or not math.isfinite(b):
                    raise ConfigError(source, f"{path}.{bound}", f"expected a finite number, got {b!r}")
            low, high = spec["low"], spec["high"]
            if not low <= high:
                raise ConfigError(source, path, f"expected low <= high, got low = {low!r}, high = {high!r}")
            integer = spec.get("integer", isinstance(low, int) and isinstance(high, int))
            if not isinstance(integer, bool):
                raise ConfigError(source, f"{path}.integer", f"expected true or false, got {integer!r}")
            if integer and (low != int(low) or high != int(high)):
                raise ConfigError(source, path, "integer ranges need whole-number bounds")
            params.append(SampleParam(name, low=low, high=high, integer=integer))
        origin[name] = "sample.params"
    return SampleSpec(n=n, seed=seed, params=tuple(params))


def parse_sweep(data: dict, source: str) -> Sweep:
    """Check a sweep dict's tables and freeze it (`Sweep.runs()` then checks every run)."""
    data = _flattened(data)
    for table in data:
        if table not in TABLES:
            raise ConfigError(source, table, f"unknown table (expected {', '.join(TABLES)})")
        if not isinstance(data[table], dict):
            raise ConfigError(source, table, "expected a table")
    meta = data.get("sweep", {})
    for key in meta:
        if key not in ("name", "description"):
            raise ConfigError(source, f"sweep.{key}", "unknown key (expected name, description)")
    name = meta.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ConfigError(source, "sweep.name", f"expected a non-empty string, got {name!r}")

    origin: dict[str, str] = {}
    base = data.get("base", {})
    for key, value in base.items():
        _check_key(source, "base", key)
        _check_value(source, f"base.{key}", value)
        origin[key] = "base"

    grid = []
    for key, values in data.get("grid", {}).items():
        path = f"grid.{key}"
        _check_key(source, "grid", key)
        if key in origin:
            raise ConfigError(source, path, "also set in [base]; give it in one table")
        if not isinstance(values, list) or not values:
            raise ConfigError(source, path, f"expected a non-empty list of values, got {values!r}")
        if key in _LIST_VALUED and not all(isinstance(v, (list, str)) for v in values):
            raise ConfigError(source, path, f"expected a list of {key} values, each itself a list (e.g. [[1], [1, 5]]), got {values!r}")
        seen = []
        for v in values:
            _check_value(source, path, v)
            c = _canonical(v)
            if c in seen:
                raise ConfigError(source, path, f"value {v!r} is listed twice")
            seen.append(c)
        grid.append((key, tuple(values)))
        origin[key] = "grid"

    sample = _parse_sample(source, data["sample"], origin) if "sample" in data else None

    output = data.get("output", {})
    for key in output:
        if key != "fcd":
            raise ConfigError(source, f"output.{key}", "unknown key (expected fcd)")
    fcd = output.get("fcd", "keep")
    if fcd not in FCD_MODES:
        raise ConfigError(source, "output.fcd", f"expected one of {', '.join(FCD_MODES)}, got {fcd!r}")

    all_keys = set(origin)
    if "scenario" not in all_keys and SUMOCFG_KEY not in all_keys:
        raise ConfigError(source, "base.scenario", "missing (a bundled scenario such as paper-IV, a .toml path, or sumocfg)")
    if "scenario" in all_keys and SUMOCFG_KEY in all_keys:
        raise ConfigError(source, f"{origin[SUMOCFG_KEY]}.{SUMOCFG_KEY}", "give scenario or sumocfg, not both")
    sweep = Sweep(source=source, name=name, base=dict(base), grid=tuple(grid), sample=sample, fcd=fcd, origin=origin)
    return sweep


def _flatten(table: dict, prefix: str = "", leaf=lambda value: not isinstance(value, dict)) -> dict:
    """Nested TOML tables as dotted keys: `simulation.duration_s = 60` unquoted is one setting."""
    out: dict = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if leaf(value):
            out[name] = value
        else:
            out.update(_flatten(value, f"{name}.", leaf))
    return out


def _sample_leaf(value: Any) -> bool:
    return not isinstance(value, dict) or bool(set(value) & {"low", "high", "choices", "integer"})


def _flattened(data: dict) -> dict:
    out = dict(data)
    for table in ("base", "grid"):
        if isinstance(out.get(table), dict):
            out[table] = _flatten(out[table])
    if isinstance(out.get("sample"), dict) and isinstance(out["sample"].get("params"), dict):
        out["sample"] = {**out["sample"], "params": _flatten(out["sample"]["params"], leaf=_sample_leaf)}
    return out


def _relative_paths(data: dict, folder: Path) -> dict:
    """Scenario / sumocfg paths in a sweep file are relative to the file's folder."""

    def fix(key: str, value: Any) -> Any:
        if key in ("scenario", SUMOCFG_KEY) and isinstance(value, str) and ("/" in value or value.endswith((".toml", ".sumocfg"))):
            p = Path(value)
            return str(p if p.is_absolute() else (folder / p))
        return value

    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    if isinstance(out.get("base"), dict):
        out["base"] = {k: fix(k, v) for k, v in out["base"].items()}
    if isinstance(out.get("grid"), dict):
        out["grid"] = {k: ([fix(k, x) for x in v] if isinstance(v, list) else v) for k, v in out["grid"].items()}
    return out


def resolve_sweep_path(name_or_path: str) -> Path:
    """A sweep file path, or the name of a bundled study (`dpda-delay`)."""
    from sumo_attacks.core.resources import resolve_toml, scenarios_dir

    folder = scenarios_dir()
    return resolve_toml(name_or_path, folder / "sweeps" if folder is not None else None, "sweep")


def load_sweep(name_or_path: str | Path) -> Sweep:
    """Read and check a sweep file (bundled study name or path). Nothing runs."""
    path = resolve_sweep_path(str(name_or_path))
    data = load_toml(path)
    return parse_sweep(_relative_paths(data, path.parent), str(path))


# --------------------------------------------------------------------------- statistics


from sumo_attacks.core.stats import wilson_interval  # noqa: E402,F401  (moved to core.stats; re-exported)


# --------------------------------------------------------------------------- running a sweep

RESULTS_REFRESH_S = 30.0  # results.parquet is rewritten this often while a sweep runs


@dataclass(frozen=True)
class SweepOutcome:
    out_dir: Path
    total: int
    ok: int
    failed: int
    skipped: int
    results_path: Path
    wall_time_s: float


class _DirLock:
    """An exclusive lock on DIR/.sweep.lock: two sweeps must not write one folder at once."""

    def __init__(self, out_dir: Path):
        self.path = Path(out_dir) / ".sweep.lock"
        self._fh = None

    def __enter__(self) -> "_DirLock":
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            return self
        self._fh = self.path.open("a")
        try:
            fcntl.flock(self._fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._fh.close()
            self._fh = None
            raise ConfigError("--out", str(self.path.parent), "another sweep is writing into this folder") from None
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fh is not None:
            self._fh.close()


def run_sweep(
    sweep: Sweep,
    out_dir: Path,
    *,
    workers: int = 1,
    resume: bool = False,
    executor: str = "local",
    scheduler: str | None = None,
    progress: bool = True,
    runs: list[RunSpec] | None = None,
) -> SweepOutcome:
    """Run every run of a sweep not yet finished in out_dir; write DIR/runs/* and DIR/results.parquet."""
    import sys
    import time

    from sumo_attacks.campaigns import results
    from sumo_attacks.campaigns.executors import make_executor

    started = time.perf_counter()
    runs = sweep.runs() if runs is None else runs
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("--out", str(out_dir), "exists and is not a folder")
    engine = make_executor(executor, workers, scheduler)  # checks the options before any write
    out_dir.mkdir(parents=True, exist_ok=True)
    with _DirLock(out_dir):
        root = results.runs_dir(out_dir)
        existing = [p for p in root.iterdir() if not p.name.startswith(".")] if root.is_dir() else []
        if existing and not resume:
            raise ConfigError("--out", str(out_dir), f"already holds {len(existing)} run folder(s): pass --resume to continue that sweep, or choose another folder")
        results.clean_partials(out_dir)
        if Path(sweep.source).is_file():
            from sumo_attacks.run.outputs import write_text_atomic

            write_text_atomic(out_dir / "sweep.toml", Path(sweep.source).read_text(encoding="utf-8"))
        finished = {r.run_id for r in runs if results.is_finished(results.run_dir(out_dir, r.run_id))}
        tasks = [
            results.RunTask(r.run_id, r.settings, r.swept, str(out_dir.resolve()), sweep.fcd, sweep.source)
            for r in runs
            if r.run_id not in finished
        ]
        meta = {"sweep": sweep.name, "source": sweep.source, "swept": list(sweep.swept), "runs": len(runs)}
        rows = {rid: results.row_from_run_dir(results.run_dir(out_dir, rid)) for rid in finished}
        counts = {"ok": 0, "failed": 0}
        bar = _progress(len(runs), len(finished), progress)
        last_write = time.monotonic()
        previous_sigterm = _sigterm_as_interrupt()
        try:
            if tasks:
                with engine:
                    for row in engine.map_unordered(tasks):
                        rows[row["run_id"]] = row
                        counts["ok" if row["status"] == results.STATUS_OK else "failed"] += 1
                        bar.set_postfix(ok=counts["ok"], failed=counts["failed"], skipped=len(finished), refresh=False)
                        bar.update(1)
                        if time.monotonic() - last_write > RESULTS_REFRESH_S:
                            results.write_results(list(rows.values()), out_dir, meta)
                            last_write = time.monotonic()
        finally:
            _restore_sigterm(previous_sigterm)
            bar.close()
            # from the folders on disk: what is published is what counts, even after an interrupt
            path = results.write_results(results.collect_rows(out_dir, [r.run_id for r in runs]), out_dir, meta)
    if progress:
        sys.stderr.flush()
    return SweepOutcome(out_dir, len(runs), counts["ok"], counts["failed"], len(finished), path, time.perf_counter() - started)


def _sigterm_as_interrupt():
    """`kill PID` stops a sweep like Ctrl-C: workers shut down, results.parquet written."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    return signal.signal(signal.SIGTERM, interrupt)


def _restore_sigterm(previous) -> None:
    import signal

    if previous is not None:
        signal.signal(signal.SIGTERM, previous)


def _progress(total: int, initial: int, enabled: bool):
    import sys

    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, file=sys.stderr, unit="run", dynamic_ncols=True, mininterval=0.5, disable=not enabled, desc="sweep")
    bar.set_postfix(ok=0, failed=0, skipped=initial, refresh=False)
    return bar

