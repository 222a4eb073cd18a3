"""The plan file of a run on a user's network: one TOML file with what the plug-in does to it.

    attack = "ba"
    targets = "fraction:0.05"          # or "param" (vehicles/vTypes with sumo-attacks.target=true)
    windows = [[300, 600]]             # or window = "300:600"
    intermittent = "10:30"             # optional: on 10 s at the start of every 30 s
    random_onset = 60                  # optional: one 60 s window at a seeded random start
    seed = 7
    follow_model = "own"               # own | idm
    command_truth = false              # optional: command also the steps the attack passes the truth
    lookahead_m = 1000

    [params]                           # the attack's parameters (`sumo-attacks attacks`)
    hidden = 2

    [outputs]
    dir = "out/mine"                   # attach(plan=...) writes here (the CLI takes --out)
    fcd_scope = "attacked"             # all | attacked | none
    fcd_radius_m = 50

It serves `sumo-attacks run --sumocfg FILE --plan plan.toml` (options given on the command line
win), `sumo_attacks.attach(conn, plan="plan.toml")` and a sweep's base (`plan = "plan.toml"`).
The whole file is checked before SUMO starts; an error names the file and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import parse_schedule
from sumo_attacks.core.tomlio import load_toml
from sumo_attacks.run.config import FCD_SCOPES, FOLLOW_MODELS, AttackPlan
from sumo_attacks.run.plan_keywords import keyword_error, make_plan

TOP_KEYS = ("attack", "targets", "window", "windows", "intermittent", "random_onset", "seed", "follow_model",
            "command_truth", "lookahead_m", "params", "outputs")
OUTPUT_KEYS = ("dir", "fcd_scope", "fcd_radius_m")


@dataclass(frozen=True)
class PlanFile:
    """A validated plan file: the AttackPlan, the output folder it names (or None) and the flat run
    settings it stands for (sumo_attacks/run/config.py: RUN_KEYS and attack parameters)."""

    path: Path
    plan: AttackPlan | None  # None when the caller gives the targets or windows (load_plan's `given`)
    out: Path | None
    settings: dict[str, Any]


def load_plan(path: str | Path, given: frozenset[str] = frozenset()) -> PlanFile:
    """Read and check a plan file whole; ConfigError(file, field, ...) on anything wrong. `given`:
    the settings the caller gives itself (the CLI's `--targets`, `--window`), which the file may
    then leave out; a plan file without them has `plan` None (the caller builds the run's plan)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "", "plan file not found")
    data = load_toml(path)
    return parse_plan(data, path, given)


def parse_plan(data: Mapping[str, Any], path: Path, given: frozenset[str] = frozenset()) -> PlanFile:
    source = str(path)
    if not isinstance(data, Mapping):
        raise ConfigError(source, "", "expected a TOML table")
    for key in data:
        if key not in TOP_KEYS:
            raise ConfigError(source, key, f"unknown key (expected one of {', '.join(TOP_KEYS)})")
    settings: dict[str, Any] = {}
    attack = _string(data, "attack", source, "none")
    settings["attack"] = attack
    targets, windows = None, None
    if "targets" in data:
        targets = _string(data, "targets", source)
        settings["targets"] = targets
    elif "targets" not in given:
        raise ConfigError(source, "targets", "required: a target spec such as fraction:0.05, type:T or param")
    if "window" in data and "windows" in data:
        raise ConfigError(source, "windows", "give windows = [[start_s, end_s], ...] or window = \"START:END\", exactly one")
    if "window" in data or "windows" in data:
        windows = _windows(data, source)
        settings["window"] = ",".join(f"{a:g}:{b:g}" for a, b in windows)
    elif "window" not in given:
        raise ConfigError(source, "windows", "give windows = [[start_s, end_s], ...] or window = \"START:END\", exactly one")
    intermittent = data.get("intermittent")
    if intermittent is not None:
        if not isinstance(intermittent, str):
            raise ConfigError(source, "intermittent", f"expected ON:PERIOD in seconds such as \"10:30\", got {intermittent!r}")
        settings["intermittent"] = intermittent
    random_onset = data.get("random_onset")
    if random_onset is not None:
        if isinstance(random_onset, bool) or not isinstance(random_onset, (int, float, str)):
            raise ConfigError(source, "random_onset", f"expected a duration in seconds, got {random_onset!r}")
        settings["random_onset"] = random_onset
    seed = data.get("seed")
    if seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31:
            raise ConfigError(source, "seed", f"expected a whole number in [0, 2^31), got {seed!r}")
        settings["seed"] = seed
    follow_model = _string(data, "follow_model", source, "own")
    if follow_model not in FOLLOW_MODELS:
        raise ConfigError(source, "follow_model", f"expected one of {', '.join(FOLLOW_MODELS)}, got {follow_model!r}")
    settings["follow_model"] = follow_model
    command_truth = data.get("command_truth", False)
    if not isinstance(command_truth, bool):
        raise ConfigError(source, "command_truth", f"expected true or false, got {command_truth!r}")
    if command_truth:
        settings["command_truth"] = True
    lookahead = _number(data, "lookahead_m", source, None, positive=True)
    if lookahead is not None:
        settings["lookahead_m"] = lookahead
    params = data.get("params", {})
    if not isinstance(params, Mapping):
        raise ConfigError(source, "params", "expected a table of the attack's parameters")
    for key, value in params.items():
        if key in settings or key in TOP_KEYS:
            raise ConfigError(source, f"params.{key}", "is a plan key, not an attack parameter")
        settings[key] = value
    out = _outputs(data.get("outputs", {}), source, settings, path.parent)
    if targets is None or windows is None:  # the caller gives them (and checks the whole run's settings)
        return PlanFile(path=path, plan=None, out=out, settings=settings)
    try:
        plan = make_plan(attack, dict(params), targets, windows, seed, intermittent=intermittent, random_onset=random_onset,
                         follow_model=follow_model, lookahead_m=lookahead if lookahead is not None else 1000.0,
                         command_truth=command_truth, source=source)
    except ConfigError as exc:
        raise keyword_error(exc, source) from None
    return PlanFile(path=path, plan=plan, out=out, settings=settings)


def _string(data: Mapping[str, Any], key: str, source: str, default: str | None = None) -> str:
    value = data.get(key, default)
    if not isinstance(value, str) or not value:
        raise ConfigError(source, key, f"expected a non-empty string, got {value!r}")
    return value


def _number(data: Mapping[str, Any], key: str, source: str, default, positive: bool = False, field: str | None = None):
    if key not in data:
        return default
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or (
            value <= 0 if positive else value < 0):
        raise ConfigError(source, field or key, f"expected a number {'> 0' if positive else '>= 0'}, got {value!r}")
    return float(value)


def _windows(data: Mapping[str, Any], source: str) -> list[tuple[float, float]]:
    if "window" in data:
        text = data["window"]
        if not isinstance(text, str):
            raise ConfigError(source, "window", f"expected \"START:END[,START:END]\" in seconds, got {text!r}")
        try:
            return list(parse_schedule(text, None, None, 0).windows)
        except ConfigError as exc:
            raise ConfigError(source, "window", f"{exc.field}: {exc.problem}") from None
    raw = data["windows"]
    ok = isinstance(raw, list) and raw and all(
        isinstance(w, list) and len(w) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                                                    for x in w) for w in raw)
    if not ok:
        raise ConfigError(source, "windows", f"expected [[start_s, end_s], ...], got {raw!r}")
    for i, (a, b) in enumerate(raw):
        if not 0 <= a < b:
            raise ConfigError(source, f"windows[{i}]", f"expected 0 <= start < end, got [{a:g}, {b:g}]")
    return [(float(a), float(b)) for a, b in raw]


def _outputs(table: Any, source: str, settings: dict, folder: Path) -> Path | None:
    if not isinstance(table, Mapping):
        raise ConfigError(source, "outputs", "expected a table (dir, fcd_scope, fcd_radius_m)")
    for key in table:
        if key not in OUTPUT_KEYS:
            raise ConfigError(source, f"outputs.{key}", f"unknown key (expected one of {', '.join(OUTPUT_KEYS)})")
    out = None
    if "dir" in table:
        if not isinstance(table["dir"], str) or not table["dir"]:
            raise ConfigError(source, "outputs.dir", f"expected a folder path, got {table['dir']!r}")
        out = Path(table["dir"])
        if not out.is_absolute():
            out = folder / out
    scope = table.get("fcd_scope", "all")
    if scope not in FCD_SCOPES:
        raise ConfigError(source, "outputs.fcd_scope", f"expected one of {', '.join(FCD_SCOPES)}, got {scope!r}")
    if scope == "none":
        settings["no_fcd"] = True
    elif "fcd_scope" in table:
        settings["fcd_scope"] = scope
    radius = _number(table, "fcd_radius_m", source, None, field="outputs.fcd_radius_m")
    if radius is not None:
        if scope != "attacked":
            raise ConfigError(source, "outputs.fcd_radius_m", "only with fcd_scope = \"attacked\"")
        settings["fcd_radius_m"] = radius
    return out
