"""attach's keyword arguments (and a plan file's keys) made into an AttackPlan, checked as the CLI
checks its options; an error names the keyword (`attach: windows: ...`), not the CLI's flag."""

from __future__ import annotations

import math
import re
from typing import Any, Mapping

from sumo_attacks.attacks import build_attack
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import parse_schedule
from sumo_attacks.core.targets import parse_targets
from sumo_attacks.run.config import DEFAULT_LOOKAHEAD_M, FOLLOW_MODELS, SUMOCFG_SPEED_MODE, AttackPlan


def make_plan(attack: str, params: Mapping[str, Any] | None, targets: str | None, windows, seed: int | None, *,
              intermittent=None, random_onset=None, follow_model: str = "own", lookahead_m: float = DEFAULT_LOOKAHEAD_M,
              command_truth: bool = False, source: str = "attach") -> AttackPlan:
    """A validated AttackPlan from attach's keyword arguments (or a plan file's keys): an error of the
    shared parsers names the keyword (`attach: windows: ...`), not the CLI's flag (`--window`)."""
    try:
        return _make_plan(attack, params, targets, windows, seed, intermittent=intermittent, random_onset=random_onset,
                          follow_model=follow_model, lookahead_m=lookahead_m, command_truth=command_truth, source=source)
    except ConfigError as exc:
        raise keyword_error(exc, source) from None


#: the keyword (attach) or plan-file key that a shared parser's error belongs to, by the CLI flag it names
KEYWORD_OF_FLAG = {"--targets": "targets", "--window": "windows", "schedule": "windows", "--intermittent": "intermittent",
                   "--random-onset": "random_onset"}
_FLAG = re.compile(r"--(window|intermittent|random-onset|targets)\b")


def keyword_error(exc: ConfigError, source: str) -> ConfigError:
    """`exc` of a shared parser (targets, schedule, attack) as an error of `source` and its keyword:
    `--window: 50:10: ...` becomes `attach: windows: 50:10: ...`; flags named in the problem text
    (`needs exactly one --window START:END span`) become the keywords too."""
    if exc.source == source:
        return exc
    if exc.source == "attack":  # build_attack: the attack's name or one of its parameters
        return ConfigError(source, "attack" if exc.field == "attack" else f"params.{exc.field}", exc.problem)
    field = KEYWORD_OF_FLAG.get(exc.source, exc.source)
    problem = _FLAG.sub(lambda m: KEYWORD_OF_FLAG["--" + m.group(1)], exc.problem)
    return ConfigError(source, field, f"{exc.field}: {problem}" if exc.field else problem)


def _seconds(value) -> float:
    """A window's end as given to attach: a number (not a string, not a bool), finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(value)
    return float(value)


def _make_plan(attack: str, params: Mapping[str, Any] | None, targets: str | None, windows, seed: int | None, *,
               intermittent, random_onset, follow_model: str, lookahead_m: float, command_truth: bool,
               source: str) -> AttackPlan:
    if not isinstance(attack, str):
        raise ConfigError(source, "attack", f"expected an attack name, got {attack!r}")
    if not isinstance(targets, str) or not targets:
        raise ConfigError(source, "targets", "required: a target spec such as fraction:0.05 or ids:veh1,veh2")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31):
        raise ConfigError(source, "seed", f"expected a whole number from 0 to 2^31 - 1 (SUMO's --seed), got {seed!r}")
    if isinstance(lookahead_m, bool) or not isinstance(lookahead_m, (int, float)) or not (
            math.isfinite(lookahead_m) and lookahead_m > 0):
        raise ConfigError(source, "lookahead_m", f"expected a finite distance > 0 in m, got {lookahead_m!r}")
    if params is not None and not isinstance(params, Mapping):
        raise ConfigError(source, "params", f"expected a mapping of parameter names to values, got {params!r}")
    if random_onset is not None and (isinstance(random_onset, bool) or not isinstance(random_onset, (str, int, float))):
        raise ConfigError(source, "random_onset", f"expected a duration in seconds, got {random_onset!r}")
    if intermittent is not None and not isinstance(intermittent, str):
        raise ConfigError(source, "intermittent", f"expected ON:PERIOD in seconds as a string, e.g. '10:30', got {intermittent!r}")
    if follow_model not in FOLLOW_MODELS:
        raise ConfigError(source, "follow_model", f"expected one of {', '.join(FOLLOW_MODELS)}, got {follow_model!r}")
    if not isinstance(command_truth, bool):
        raise ConfigError(source, "command_truth", f"expected True or False, got {command_truth!r}")
    if command_truth and follow_model != "own":  # only "own" hands truthful steps back to SUMO
        raise ConfigError(source, "command_truth", f"only with follow_model 'own'; with {follow_model!r} every step of a "
                          "window is commanded anyway")
    try:
        pairs = [(_seconds(a), _seconds(b)) for a, b in (windows or ())]
    except (TypeError, ValueError):
        raise ConfigError(source, "windows", f"expected (start, end) pairs in seconds, got {windows!r}") from None
    if not pairs:
        raise ConfigError(source, "windows", "required: at least one (start, end) window in seconds")
    text = ",".join(f"{a!r}:{b!r}" for a, b in pairs)
    schedule = parse_schedule(text, intermittent, None if random_onset is None else str(random_onset), seed or 0)
    spec = parse_targets(targets, seed or 0)
    built = build_attack(attack, dict(params or {}))
    return AttackPlan(attack=built.name, params=tuple(sorted(dict(params or {}).items())), targets=spec.text,
                      windows_s=schedule.windows, seed=seed, lookahead_m=float(lookahead_m), speed_mode=SUMOCFG_SPEED_MODE,
                      follow_model=follow_model, command_truth=command_truth)
