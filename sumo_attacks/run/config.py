"""The one description of a run: `RunConfig`, frozen, validated whole before SUMO starts.

Every entry point (CLI `run`, `api`, sweeps, `reproduce`, `beyond`, `rerun`) builds a RunConfig
from a flat settings mapping (`RunConfig.from_settings`), whose keys are the `run` command's
options (`RUN_KEYS`; every one of them is also a sweep key), dotted scenario fields
(`simulation.duration_s`) and attack parameters by bare name (`delay_s`). run.json holds
`RunConfig.to_record()`, and `RunConfig.from_record` reads it back into the same config, so a
rerun rebuilds exactly the same run by construction.

A run has one source: a ring scenario (bundled `paper-I`.. or a scenario `.toml`) or a user's
`.sumocfg` with extra SUMO options; and one `AttackPlan` (attack, parameters, targets, windows,
seed, follow model): what the engine needs, the same for both sources and for `attach`.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from sumo_attacks.attacks import build_attack
from sumo_attacks.attacks.base import canonical_attack_name
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import Schedule, parse_schedule, parse_window
from sumo_attacks.core.targets import TargetSpec, parse_ring_targets, parse_targets
from sumo_attacks.run.scenario import from_dict, load_scenario

BACKENDS = ("libsumo", "traci")
FCD_SCOPES = ("all", "attacked", "none")
#: how SUMO writes the run's FCD (fcd.csv is read vectorised, fcd.xml streamed) and what the run folder keeps of it
FCD_FORMATS = ("csv", "xml")
FCD_MODES = ("keep", "gzip", "drop")
#: where the outputs a --sumocfg run's configuration asks for (tripinfo, detectors, logs, ...) go: where it
#: says ("config"), or into the run's folder, sumo-outputs/, and SUMO's messages into its sumo.log ("run": a
#: sweep's default, and runs of one configuration at once; run/sumo_outputs.py)
SUMO_OUTPUTS = ("config", "run")
#: which attributes a ring run's FCD file carries: "all" (FCD_ATTRIBUTES, with the devices' energy) or
#: "figures" (what the 2x2 figures and the space-time diagrams read: sumo_attacks/sumo/fcd.py,
#: FIGURE_FCD_ATTRIBUTES); the run's own metrics never come from the file (the live FCD)
FCD_ATTRIBUTE_SETS = ("all", "figures")
FOLLOW_MODELS = ("idm", "own", "cacc")  # cacc: the [platoon] scenarios (run/platoon.py)
DEFAULT_LOOKAHEAD_M = 1000.0
#: speed mode of a commanded vehicle on a user's network: bits 3 (right of way) and 4 (red lights) on,
#: safe speed (bit 0) off so the corrupted car-following can collide (docs/porting.md: measured)
SUMOCFG_SPEED_MODE = 24

#: switches of the beyond-the-paper instruments (docs/beyond.md), true/false
BEYOND_KEYS = ("devices", "detection", "mitigation", "lean_mitigation")
SUMOCFG_KEY = "sumocfg"
#: keys of a ring scenario run
RING_KEYS = ("scenario", "powertrain")
#: keys of a run on a user's .sumocfg
SUMOCFG_KEYS = ("sumocfg", "sumo_args", "intermittent", "random_onset", "fcd_scope", "fcd_radius_m", "no_fcd", "sumo_outputs")
#: the V2X message logs (docs/messages.md): `messages` = a MESSAGE_FORMATS name or absent, and their rate
MESSAGE_KEYS = ("messages", "message_rate_hz")
#: "veremi": JSON-lines files as VeReMi ships them; "veremi-gz": the same files gzip-compressed (run/messages.py)
MESSAGE_FORMATS = ("veremi", "veremi-gz")
DEFAULT_MESSAGE_RATE_HZ = 10.0  # [Hz]
#: keys of the FCD output, for both sources
FCD_KEYS = ("fcd", "fcd_format", "fcd_attributes")
#: the `run` options: every one is a settings key and a sweep key
RUN_KEYS = RING_KEYS + SUMOCFG_KEYS + FCD_KEYS + (
    "attack", "targets", "window", "seed", "backend", "gui", "lookahead_m", "follow_model", "command_truth",
) + BEYOND_KEYS + MESSAGE_KEYS


@dataclass(frozen=True)
class AttackPlan:
    """What the engine does to a simulation: which attack, on whom, when, and how it commands."""

    attack: str = "none"
    params: tuple[tuple[str, Any], ...] = ()
    targets: str = ""  # a target spec (`ids:1,5,6`, `type:T`, `fraction:0.05`, ...)
    windows_s: tuple[tuple[float, float], ...] = ()
    seed: int | None = None
    lookahead_m: float = DEFAULT_LOOKAHEAD_M
    speed_mode: int = 0
    follow_model: str = "idm"
    # follow model "own": command the vehicles also in the steps where the attack passes the truth
    # (False, the default: those steps are SUMO's own, docs/porting.md)
    command_truth: bool = False

    @property
    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)

    @property
    def schedule(self) -> Schedule:
        return Schedule(self.windows_s)

    @property
    def target_spec(self) -> TargetSpec:
        return parse_targets(self.targets, self.seed or 0)

    def to_record(self) -> dict:
        return {
            "attack": self.attack, "params": self.params_dict, "targets": self.targets,
            "windows_s": [list(w) for w in self.windows_s], "seed": self.seed, "lookahead_m": self.lookahead_m,
            "speed_mode": self.speed_mode, "follow_model": self.follow_model, "command_truth": self.command_truth,
        }


@dataclass(frozen=True)
class RunConfig:
    """One run: its source, its attack plan, its outputs and instruments, its backend."""

    plan: AttackPlan
    scenario: Any = None  # a validated sumo_attacks.run.scenario.Scenario (ring runs)
    sumocfg: str | None = None  # or a user's configuration
    sumo_args: tuple[str, ...] = ()
    backend: str = "libsumo"
    gui: bool = False
    fcd_scope: str = "all"
    fcd_radius_m: float = 0.0
    fcd_format: str = "csv"
    fcd: str = "keep"  # keep | gzip (SUMO writes fcd.csv.gz / fcd.xml.gz) | drop (measured, then deleted)
    fcd_attributes: str = "all"  # FCD_ATTRIBUTE_SETS (ring runs)
    sumo_outputs: str = "config"  # SUMO_OUTPUTS (--sumocfg runs)
    devices: bool = False
    detection: bool = False
    mitigation: bool = False
    lean_mitigation: bool = False
    control_baseline: bool = False  # take the targets over even with the `none` attack (tests)
    messages: str = ""  # "veremi": V2X message logs into DIR/messages/ (docs/messages.md); "" none
    message_rate_hz: float = DEFAULT_MESSAGE_RATE_HZ

    @property
    def is_ring(self) -> bool:
        return self.scenario is not None

    @property
    def name(self) -> str:
        return self.scenario.name if self.is_ring else str(self.sumocfg)

    def replace(self, **changes: Any) -> "RunConfig":
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ records
    def to_record(self) -> dict:
        """The run.json block `from_record` reads back into this config."""
        out: dict[str, Any] = {"plan": self.plan.to_record()}
        if self.is_ring:
            out["scenario"] = self.scenario.to_dict()
            out["scenario_file"] = self.scenario.source
        else:
            out["sumocfg"] = self.sumocfg
            out["sumo_args"] = list(self.sumo_args)
        for key in ("backend", "gui", "fcd_scope", "fcd_radius_m", "fcd_format", "fcd", "devices", "detection", "mitigation",
                    "lean_mitigation", "control_baseline"):
            out[key] = getattr(self, key)
        if self.messages:
            out["messages"], out["message_rate_hz"] = self.messages, self.message_rate_hz
        if self.fcd_attributes != "all":  # recorded only when set: older run.json files stay as they were
            out["fcd_attributes"] = self.fcd_attributes
        if self.sumo_outputs != "config":
            out["sumo_outputs"] = self.sumo_outputs
        return out

    @classmethod
    def from_record(cls, record: Mapping[str, Any], source: str = "run.json") -> "RunConfig":
        if not isinstance(record, Mapping) or not isinstance(record.get("plan"), Mapping):
            raise ConfigError(source, "run_config", "missing or not an object with a plan")
        p = record["plan"]
        flags = {}
        for key, kind in (("backend", str), ("gui", bool), ("fcd_scope", str), ("fcd_radius_m", (int, float)),
                          ("fcd_format", str), ("fcd", str), ("fcd_attributes", str), ("sumo_outputs", str),
                          ("devices", bool), ("detection", bool), ("mitigation", bool), ("lean_mitigation", bool),
                          ("control_baseline", bool), ("messages", str), ("message_rate_hz", (int, float))):
            if key in record:
                value = record[key]
                if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
                    raise ConfigError(source, f"run_config.{key}", f"unexpected value {value!r}")
                flags[key] = value
        try:
            windows = tuple((float(a), float(b)) for a, b in p.get("windows_s") or ())
            plan = AttackPlan(
                attack=str(p["attack"]), params=tuple(sorted(dict(p.get("params") or {}).items())),
                targets=str(p.get("targets") or ""), windows_s=windows, seed=p.get("seed"),
                lookahead_m=float(p.get("lookahead_m", DEFAULT_LOOKAHEAD_M)), speed_mode=int(p.get("speed_mode", 0)),
                follow_model=str(p.get("follow_model", "idm")),
                # a record from before the key commanded every step of a window
                command_truth=p.get("command_truth", True),
            )
            if not isinstance(plan.command_truth, bool):
                raise TypeError(f"command_truth {plan.command_truth!r}")
            if plan.seed is not None and (isinstance(plan.seed, bool) or not isinstance(plan.seed, int)):
                raise TypeError(f"seed {plan.seed!r}")
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(source, "run_config.plan", f"malformed ({exc})") from None
        if isinstance(record.get("scenario"), Mapping):
            scenario = from_dict(dict(record["scenario"]), f"{source}: run_config.scenario")
            derived = plan_of_scenario(scenario, plan.follow_model)
            for name in ("attack", "params", "targets", "windows_s", "seed", "lookahead_m", "speed_mode"):
                if getattr(derived, name) != getattr(plan, name):
                    raise ConfigError(source, f"run_config.plan.{name}", f"{getattr(plan, name)!r} disagrees with the "
                                      f"recorded scenario ({getattr(derived, name)!r})")
            config = cls(plan=dataclasses.replace(derived, command_truth=plan.command_truth), scenario=scenario, **flags)
        elif isinstance(record.get("sumocfg"), str):
            sumo_args = record.get("sumo_args") or []
            if not isinstance(sumo_args, list) or not all(isinstance(a, str) for a in sumo_args):
                raise ConfigError(source, "run_config.sumo_args", f"expected a list of strings, got {sumo_args!r}")
            config = cls(plan=plan, sumocfg=record["sumocfg"], sumo_args=tuple(sumo_args), **flags)
        else:
            raise ConfigError(source, "run_config", "names neither a scenario nor a sumocfg")
        try:
            config.check()
        except ConfigError as exc:  # a check names the option it would be on the command line: say where it came from
            if exc.source == source:
                raise
            named = f"{exc.source}: {exc.field}" if exc.source and exc.field else (exc.source or exc.field)
            raise ConfigError(source, f"run_config ({named})", exc.problem) from None
        return config

    # ------------------------------------------------------------------ checks
    def check(self) -> None:
        """Whatever can be checked without starting SUMO (the source's own files included)."""
        if self.backend not in BACKENDS:
            raise ConfigError("--backend", self.backend, f"expected one of {', '.join(BACKENDS)}")
        if self.gui and self.backend != "traci":
            raise ConfigError("--gui", "", "needs the traci backend")
        if self.fcd_scope not in FCD_SCOPES:
            raise ConfigError("--fcd-scope", self.fcd_scope, f"expected one of {', '.join(FCD_SCOPES)}")
        if self.fcd_format not in FCD_FORMATS:
            raise ConfigError("--fcd-format", self.fcd_format, f"expected one of {', '.join(FCD_FORMATS)}")
        if self.fcd not in FCD_MODES:
            raise ConfigError("--fcd", self.fcd, f"expected one of {', '.join(FCD_MODES)}")
        if self.sumo_outputs not in SUMO_OUTPUTS:
            raise ConfigError("sumo_outputs", self.sumo_outputs, f"expected one of {', '.join(SUMO_OUTPUTS)}")
        if self.fcd_attributes not in FCD_ATTRIBUTE_SETS:
            raise ConfigError("fcd_attributes", self.fcd_attributes, f"expected one of {', '.join(FCD_ATTRIBUTE_SETS)}")
        if self.fcd_attributes != "all" and (not self.is_ring or getattr(self.scenario, "follow_model", None) == "cacc"):
            raise ConfigError("fcd_attributes", self.fcd_attributes,
                              "only for the ring scenarios (a --sumocfg or platoon run's metrics read its FCD)")
        if not (math.isfinite(self.fcd_radius_m) and self.fcd_radius_m >= 0):
            raise ConfigError("--fcd-radius", f"{self.fcd_radius_m:g}", "expected a distance >= 0 in m")
        if self.fcd_radius_m > 0 and self.fcd_scope != "attacked":
            raise ConfigError("--fcd-radius", f"{self.fcd_radius_m:g}", f"needs --fcd-scope attacked (with --fcd-scope "
                              f"{self.fcd_scope} it would be ignored: the FCD has every vehicle or none)")
        if not (math.isfinite(self.plan.lookahead_m) and self.plan.lookahead_m > 0):
            raise ConfigError("--lookahead", f"{self.plan.lookahead_m:g}", "expected a distance > 0 in m")
        if self.plan.follow_model not in FOLLOW_MODELS:
            raise ConfigError("--follow-model", self.plan.follow_model, f"expected one of {', '.join(FOLLOW_MODELS)}")
        build_attack(self.plan.attack, self.plan.params_dict)
        if self.messages and self.messages not in MESSAGE_FORMATS:
            raise ConfigError("--messages", self.messages, f"expected one of {', '.join(MESSAGE_FORMATS)}")
        if not (math.isfinite(self.message_rate_hz) and self.message_rate_hz > 0):
            raise ConfigError("--message-rate", f"{self.message_rate_hz:g}", "expected a rate > 0 in Hz")
        if not self.is_ring:
            if self.devices or self.detection or self.mitigation:
                raise ConfigError("--devices/--detect/--mitigate", "", "only for the ring scenarios so far (not with --sumocfg)")


def plan_of_scenario(scenario, follow_model: str = "idm") -> AttackPlan:
    """The attack plan a ring scenario describes (its attack table and simulation settings)."""
    sim = scenario.simulation
    return AttackPlan(
        attack=scenario.attack.name, params=scenario.attack.params, targets="ids:" + ",".join(scenario.attack.targets),
        windows_s=(tuple(scenario.attack.window_s),), seed=sim.seed, lookahead_m=sim.lookahead_m, speed_mode=sim.speed_mode,
        follow_model=getattr(scenario, "follow_model", follow_model),  # a platoon scenario fixes its own
    )


# ---------------------------------------------------------------------- from settings

def _flag(settings: Mapping[str, Any], key: str, source: str, field_of) -> bool:
    value = settings.get(key, False)
    if not isinstance(value, bool):
        raise ConfigError(source, field_of(key), f"expected true or false, got {value!r}")
    return value


def _number(settings: Mapping[str, Any], key: str, default: float, source: str, field_of) -> float:
    value = settings.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(source, field_of(key), f"expected a number, got {value!r}")
    return float(value)


def _window_text(value: Any, source: str, field: str) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
        return f"{value[0]}:{value[1]}"
    raise ConfigError(source, field, f"expected START:END (e.g. 60:90) or [start_s, end_s], got {value!r}")


def from_settings(settings: Mapping[str, Any], source: str = "settings", field_of=None) -> RunConfig:
    """The validated RunConfig of a flat settings mapping (nothing is run)."""
    field_of = field_of or (lambda key: key)
    if not isinstance(settings, Mapping):  # before: dict() raised TypeError or ValueError, or took a list of pairs
        raise ConfigError(source, "", f"expected a mapping of setting names to values, got {type(settings).__name__}")
    for key in settings:
        if not isinstance(key, str) or not key.strip():
            raise ConfigError(source, repr(key), "expected a setting name (a non-empty string)")
    settings = dict(settings)
    if isinstance(settings.get("attack"), str):  # attack names in any case (`DPDA`)
        settings["attack"] = canonical_attack_name(settings["attack"])
    has_ring, has_cfg = "scenario" in settings, "sumocfg" in settings
    if has_ring == has_cfg:
        raise ConfigError(source, "scenario", "give a scenario (paper-I .. paper-IV or a .toml file) or a sumocfg, exactly one")
    for key in ("backend", "follow_model", "fcd_scope") + FCD_KEYS:
        if key in settings and not isinstance(settings[key], str):
            raise ConfigError(source, field_of(key), f"expected a string, got {settings[key]!r}")
    seed = settings.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31):
        raise ConfigError(source, field_of("seed"), f"expected a whole number in [0, 2^31), got {seed!r}")
    flags = {k: _flag(settings, k, source, field_of) for k in ("gui",) + BEYOND_KEYS}
    if flags["mitigation"]:
        flags["detection"] = True
    backend = settings.get("backend", "traci" if flags["gui"] else "libsumo")
    common = dict(backend=backend, gui=flags["gui"], devices=flags["devices"], detection=flags["detection"],
                  fcd_format=settings.get("fcd_format", "csv"), fcd=settings.get("fcd", "keep"),
                  fcd_attributes=settings.get("fcd_attributes", "all"),
                  mitigation=flags["mitigation"], lean_mitigation=flags["lean_mitigation"])
    messages = settings.get("messages") or ""
    if not isinstance(messages, str) or (messages and messages not in MESSAGE_FORMATS):
        raise ConfigError(source, field_of("messages"), f"expected one of {', '.join(MESSAGE_FORMATS)}, got {messages!r}")
    if messages:
        common["messages"] = messages
        common["message_rate_hz"] = _number(settings, "message_rate_hz", DEFAULT_MESSAGE_RATE_HZ, source, field_of)
        if common["message_rate_hz"] <= 0:
            raise ConfigError(source, field_of("message_rate_hz"), f"expected a rate > 0 in Hz, got {common['message_rate_hz']:g}")
    elif settings.get("message_rate_hz") is not None:  # before: silently ignored
        raise ConfigError(source, field_of("message_rate_hz"), "needs messages (--messages veremi): without them no message is written")
    follow_model = settings.get("follow_model", "idm" if has_ring else "own")
    if has_ring:
        config = _ring_config(settings, source, field_of, follow_model, common)
    else:
        config = _sumocfg_config(settings, source, field_of, follow_model, common)
    command_truth = _flag(settings, "command_truth", source, field_of)
    if command_truth and config.plan.follow_model != "own":  # before: silently ignored (only "own" hands steps back)
        raise ConfigError(source, field_of("command_truth"), f"only with follow model own (--follow-model own); with "
                          f"{config.plan.follow_model!r} every step of a window is commanded anyway")
    if command_truth:
        config = dataclasses.replace(config, plan=dataclasses.replace(config.plan, command_truth=True))
    config.check()
    return config


def _ring_config(settings: dict, source: str, field_of, follow_model: str, common: dict) -> RunConfig:
    for key in SUMOCFG_KEYS:
        if key in settings and key != "sumocfg":
            raise ConfigError(source, field_of(key), "only with a sumocfg (the ring scenarios take their settings from the scenario file)")
    overrides: dict[str, Any] = {}
    for key, value in settings.items():
        if key in ("scenario", "backend", "gui", "follow_model", "command_truth") + BEYOND_KEYS + MESSAGE_KEYS + FCD_KEYS:
            continue
        if key == "powertrain":
            overrides["fleet.powertrain"] = value
        elif key == "attack":
            overrides["attack.name"] = value
        elif key == "targets":
            overrides["attack.targets"] = _ring_targets(value, source, field_of)
        elif key == "window":
            overrides["attack.window_s"] = _ring_window(value, source, field_of)
        elif key == "seed":
            overrides["simulation.seed"] = value
        elif key == "lookahead_m":
            overrides["simulation.lookahead_m"] = value
        else:
            overrides[key] = value
    scenario = load_scenario(str(settings["scenario"]), overrides)
    return RunConfig(plan=plan_of_scenario(scenario, follow_model), scenario=scenario, **common)


def _ring_targets(value: Any, source: str, field_of) -> Any:
    if isinstance(value, str):
        return parse_ring_targets(value)
    return value


def _ring_window(value: Any, source: str, field_of) -> Any:
    if isinstance(value, str):
        return parse_window(value)
    return value


def _sumocfg_config(settings: dict, source: str, field_of, follow_model: str, common: dict) -> RunConfig:
    for key in settings:
        if "." in key:
            raise ConfigError(source, field_of(key), "scenario fields do not apply to a sumocfg run (SUMO options go in sumo_args)")
        if key in RING_KEYS:
            raise ConfigError(source, field_of(key), "only for the ring scenarios, not with sumocfg")
    for key, example in (("targets", "fraction:0.05"), ("window", "60:90")):
        if key not in settings:
            raise ConfigError(source, field_of(key), f"required with sumocfg, e.g. {example}")
    path = Path(str(settings["sumocfg"]))
    if not path.is_file():
        raise ConfigError(str(path), "", "sumocfg file not found")
    sumo_args = settings.get("sumo_args", [])
    if not isinstance(sumo_args, (list, tuple)) or not all(isinstance(a, str) for a in sumo_args):
        raise ConfigError(source, field_of("sumo_args"), f"expected a list of SUMO options as strings, got {sumo_args!r}")
    seed = settings.get("seed")
    if not isinstance(settings["targets"], str):
        raise ConfigError(source, field_of("targets"), f"expected a target spec such as fraction:0.05, got {settings['targets']!r}")
    spec = parse_targets(settings["targets"], seed or 0)
    for key in ("intermittent", "random_onset"):
        if settings.get(key) is not None and not isinstance(settings[key], (str, int, float)):
            raise ConfigError(source, field_of(key), f"expected a string such as 10:30, got {settings[key]!r}")
    intermittent = settings.get("intermittent")
    random_onset = settings.get("random_onset")
    schedule = parse_schedule(_window_text(settings["window"], source, field_of("window")),
                              None if intermittent is None else str(intermittent),
                              None if random_onset is None else str(random_onset), seed or 0)
    no_fcd = _flag(settings, "no_fcd", source, field_of)
    fcd_scope = "none" if no_fcd else settings.get("fcd_scope", "all")
    known = set(RUN_KEYS)
    params = tuple(sorted((k, v) for k, v in settings.items() if k not in known))
    try:  # the attack and its parameters named as given (the ring's scenario checks do the same)
        build_attack(str(settings.get("attack", "none")), dict(params))
    except ConfigError as exc:
        raise ConfigError(source, field_of(exc.field), exc.problem) from None
    plan = AttackPlan(
        attack=str(settings.get("attack", "none")), params=params, targets=spec.text, windows_s=schedule.windows, seed=seed,
        lookahead_m=_number(settings, "lookahead_m", DEFAULT_LOOKAHEAD_M, source, field_of), speed_mode=SUMOCFG_SPEED_MODE,
        follow_model=follow_model,
    )
    sumo_outputs = settings.get("sumo_outputs", "config")
    if sumo_outputs not in SUMO_OUTPUTS:
        raise ConfigError(source, field_of("sumo_outputs"), f"expected one of {', '.join(SUMO_OUTPUTS)}, got {sumo_outputs!r}")
    return RunConfig(plan=plan, sumocfg=str(path), sumo_args=tuple(sumo_args), fcd_scope=fcd_scope,
                     fcd_radius_m=_number(settings, "fcd_radius_m", 0.0, source, field_of), sumo_outputs=sumo_outputs, **common)
