"""A user's own SUMO configuration (.sumocfg), read safely: its files, its time span, its vTypes.

The plug-in never rewrites the user's files. It reads the .sumocfg (with `sumo_attacks.sumo.xmlsafe`),
resolves its net, route and additional files relative to the .sumocfg's folder (as SUMO does),
and reads from the route and additional files the vTypes (for the attacked vehicles' IDM
parameters and for validating `--targets type:`) and the vehicle ids they can produce (for
validating `--targets ids:`).

Car-following parameters. TraCI reports a vehicle's accel, decel, emergencyDecel, minGap, tau
and maxSpeed (with SUMO's vClass defaults applied), but not IDM's acceleration exponent delta.
So delta comes from the files: the vType's `delta` attribute (or a nested `<carFollowing-IDM>`
element), SUMO's default 4 where absent. A vType whose carFollowModel is not IDM (Krauss, the
SUMO default, ACC, CACC, ...) is driven, while attacked, by the IDM law with its own accel,
decel, minGap, tau and maxSpeed and delta 4: the attack corrupts what an IDM-type ACC sees, and
those five attributes mean the same in every SUMO model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.targets import KnownIds
from sumo_attacks.sumo.input_files import check_sumo_inputs
from sumo_attacks.sumo.options import is_true, options_from_args as _options_from_args, parse_time_s, substitute_environment
from sumo_attacks.sumo.xmlsafe import iter_elements, parse

#: SUMO's default for IDM's acceleration exponent (MSCFModel_IDM)
SUMO_DEFAULT_IDM_DELTA = 4.0
#: the vTypes SUMO defines itself
SUMO_BUILTIN_VTYPES = frozenset(
    {"DEFAULT_VEHTYPE", "DEFAULT_PEDTYPE", "DEFAULT_BIKETYPE", "DEFAULT_CONTAINERTYPE", "DEFAULT_TAXITYPE", "DEFAULT_RAILTYPE"}
)

_OPTION_ALIASES = {
    "net-file": ("net-file", "n"),
    "route-files": ("route-files", "r"),
    "additional-files": ("additional-files", "a"),
    "begin": ("begin", "b"),
    "end": ("end", "e"),
    "step-length": ("step-length",),
    "seed": ("seed",),
    "collision-output": ("collision-output",),
    "fcd-output": ("fcd-output",),
}


#: more vehicles than this in the files are not listed one by one in advance (candidate_ids: None)
MAX_LISTED_VEHICLES = 10_000_000


@dataclass(frozen=True)
class VTypeInfo:
    id: str
    car_follow_model: str  # "IDM", "Krauss" (SUMO's default), ...
    delta: float  # IDM's exponent: the file's, or SUMO's default 4
    attributes: dict = field(default_factory=dict, compare=False)

    @property
    def is_idm(self) -> bool:
        return self.car_follow_model == "IDM"


@dataclass(frozen=True)
class DemandEntry:
    """A vehicle, trip or flow of the route/additional files (a flow's vehicles are `ID.0`, `ID.1`, ...)."""

    id: str
    type_id: str  # as written (may be a vTypeDistribution); DEFAULT_VEHTYPE when absent
    flow: bool = False
    begin_s: float | None = None
    end_s: float | None = None
    number: int | None = None
    period_s: float | None = None  # period, or 3600 / vehsPerHour
    per_second: bool = False  # probability flow: at most one vehicle per second

    def max_vehicles(self, sim_end_s: float | None) -> int | None:
        """An upper bound of the vehicles this entry creates (None when it cannot be known)."""
        if not self.flow:
            return 1
        if self.number is not None:
            return self.number
        begin = self.begin_s or 0.0
        end = self.end_s if self.end_s is not None else sim_end_s
        if end is None:
            return None
        if self.period_s:
            return max(0, math.ceil((end - begin) / self.period_s - 1e-9)) + 1
        if self.per_second:
            return max(0, math.ceil(end - begin)) + 1
        return None


@dataclass(frozen=True)
class SumoConfig:
    path: Path
    net_file: Path | None
    route_files: tuple[Path, ...]
    additional_files: tuple[Path, ...]
    begin_s: float
    end_s: float | None  # None: the config runs until all vehicles have left
    step_length_s: float
    options: dict  # every option of the file, name -> value text
    vtypes: dict  # id -> VTypeInfo
    distributions: frozenset[str]
    known_ids: KnownIds
    demand: tuple[DemandEntry, ...] = ()
    # the FCD device's parameters on vTypes and vehicles: (file, element, key, value), see fcd_device_params
    fcd_params: tuple[tuple[str, str, str, str], ...] = ()

    def candidate_ids(self, keep) -> list[str] | None:
        """Every vehicle id the files can create for which keep(id, written type) holds, or None
        when a flow's size cannot be known (no number, no end)."""
        out = []
        listed = 0
        for entry in self.demand:
            n = entry.max_vehicles(self.end_s)
            if n is None:
                return None
            listed += n if entry.flow else 1
            if listed > MAX_LISTED_VEHICLES:  # a flow of 10^14 vehicles: not listed in advance (it ran out of memory)
                return None
            ids = [entry.id] if not entry.flow else [f"{entry.id}.{k}" for k in range(n)]
            out.extend(i for i in ids if keep(i, entry.type_id))
        return out

    @property
    def type_ids(self) -> frozenset[str]:
        return frozenset(self.vtypes) | SUMO_BUILTIN_VTYPES

    def delta_of(self, type_id: str) -> float:
        info = self.vtypes.get(type_id)
        return info.delta if info is not None else SUMO_DEFAULT_IDM_DELTA

    def output_path(self, option: str) -> Path | None:
        """Where the configuration itself writes an output (relative to the .sumocfg, as SUMO resolves it)."""
        value = self.options.get(option)
        return (self.path.parent / value).resolve() if value else None


def fcd_thinning(cfg: SumoConfig, extra_args: list[str] | tuple[str, ...], own_explicit: bool = False) -> list[tuple[str, str]]:
    """The SUMO options, (name, value), of the configuration or after `--` (which wins) that thin the FCD
    SUMO writes to fewer vehicles, steps or places: a recording period longer than the step, a recording
    begin after the simulation's, a device probability below 1, named vehicles (`own_explicit`: the
    plug-in names them itself), edge or shape filters. A value SUMO cannot read is left to SUMO."""
    given = {**cfg.options, **_options_from_args(list(extra_args))}

    def seconds(name: str) -> float | None:
        try:
            return parse_time_s(given[name], str(cfg.path), name) if given.get(name, "").strip() else None
        except ConfigError:
            return None

    found = []
    period = seconds("device.fcd.period")
    if period is not None and period > cfg.step_length_s + 1e-9:
        found.append(("device.fcd.period", given["device.fcd.period"]))
    begin = seconds("device.fcd.begin")
    if begin is not None and begin > cfg.begin_s + 1e-9:
        found.append(("device.fcd.begin", given["device.fcd.begin"]))
    try:
        probability = float(given.get("device.fcd.probability", "-1"))
    except ValueError:
        probability = -1.0
    if 0.0 <= probability < 1.0:  # SUMO's default, -1: every vehicle of a run with an fcd-output
        found.append(("device.fcd.probability", given["device.fcd.probability"]))
    named = () if own_explicit else ("device.fcd.explicit",)
    for name in named + ("fcd-output.filter-edges.input-file", "fcd-output.filter-shapes"):
        if given.get(name, "").strip():
            found.append((name, given[name]))
    return found


#: the parameters of a vType or vehicle that assign SUMO's FCD device to its vehicles (or not)
FCD_DEVICE_PARAMS = ("has.fcd.device", "device.fcd.probability")


def fcd_device_params(cfg: SumoConfig) -> list[tuple[str, str, str, list[str]]]:
    """The vType and vehicle parameters of the route and additional files that keep vehicles out of
    the FCD SUMO writes: `has.fcd.device` false, or `device.fcd.probability` below 1 (SUMO reads both,
    a vehicle's before its vType's, before the options). As (file, key, value, [elements]), one per
    file, key and value, in file order. A probability SUMO cannot read is left to SUMO."""
    grouped: dict[tuple[str, str, str], list[str]] = {}
    for file, element, key, value in cfg.fcd_params:
        if key == "has.fcd.device":
            thins = not is_true(value)
        else:
            try:
                thins = 0.0 <= float(value) < 1.0
            except ValueError:
                thins = False
        if thins:
            grouped.setdefault((file, key, value), []).append(element)
    return [(file, key, value, elements) for (file, key, value), elements in grouped.items()]


def read_sumocfg(path: Path, extra_args: list[str] | tuple[str, ...] = ()) -> SumoConfig:
    """Read a .sumocfg and the vTypes and vehicle ids of its route and additional files.

    `extra_args` are the options the user passes on to SUMO after `--`; those that change the
    time span or the files (`--end`, `--begin`, `--route-files`, ...) override the file's, as in SUMO.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "", "sumocfg file not found")
    check_sumo_inputs(path, extra_args)  # every XML file SUMO will read: no DOCTYPE, no external reference
    tree = parse(path)
    root = tree.getroot()
    options: dict[str, str] = {}
    for element in root.iter():
        if not isinstance(element.tag, str) or element is root:
            continue
        value = element.get("value")
        if value is not None:
            options[element.tag] = substitute_environment(value)  # `${HOME}/net.xml`, as SUMO reads it
    if not options:
        raise ConfigError(str(path), root.tag, "no SUMO options in this file (expected e.g. <net-file value=\"...\"/>)")
    base = path.parent
    resolved: dict[str, str] = {}
    for name, aliases in _OPTION_ALIASES.items():
        for alias in aliases:
            if alias in options:
                resolved[name] = options[alias]
    cli_base = Path.cwd()
    cli = _options_from_args(list(extra_args))
    for name, aliases in _OPTION_ALIASES.items():
        for alias in aliases:
            if alias in cli:
                resolved[name] = cli[alias]
    source = str(path)

    def files(option: str) -> tuple[Path, ...]:
        text = resolved.get(option, "")
        root_dir = cli_base if any(a in cli for a in _OPTION_ALIASES[option]) else base
        return tuple((root_dir / item.strip()) for item in text.split(",") if item.strip())

    net = files("net-file")
    routes = files("route-files")
    additionals = files("additional-files")
    if not net:  # SUMO would refuse it, and a sumo process of the traci backend would not say why
        raise ConfigError(source, "net-file", "none given (in the file or after --): SUMO needs a network")
    for kind, group in (("net-file", net), ("route-files", routes), ("additional-files", additionals)):
        for f in group:
            if not f.is_file():
                raise ConfigError(source, kind, f"file not found: {f}")
    def given(option: str) -> tuple[str, str]:
        """(source, field) an error about this option names: `-- --end` when given after `--`, else the file's."""
        return (f"-- --{option}", "") if any(a in cli for a in _OPTION_ALIASES[option]) else (source, option)

    begin = parse_time_s(resolved["begin"], *given("begin")) if "begin" in resolved else 0.0
    end = parse_time_s(resolved["end"], *given("end")) if "end" in resolved else None
    if end is not None and end < 0:
        end = None  # SUMO's -1: no end
    step = parse_time_s(resolved["step-length"], *given("step-length")) if "step-length" in resolved else 1.0
    if step <= 0:
        raise ConfigError(*given("step-length"), f"expected a positive step length, got {step:g}")
    fcd_params: list[tuple[str, str, str, str]] = []
    vtypes, distributions, known, demand = _read_demand(routes + additionals, fcd_params)
    merged = dict(options)
    merged.update({k: v for k, v in resolved.items()})
    return SumoConfig(
        path=path.resolve(),
        net_file=net[0] if net else None,
        route_files=routes,
        additional_files=additionals,
        begin_s=begin,
        end_s=end,
        step_length_s=step,
        options=merged,
        vtypes=vtypes,
        distributions=frozenset(distributions),
        known_ids=known,
        demand=tuple(demand),
        fcd_params=tuple(fcd_params),
    )


def _read_demand(files: tuple[Path, ...], fcd_params: list | None = None) -> tuple[dict, set, KnownIds, list]:
    """(vTypes, vTypeDistribution ids, known ids, demand) of route and additional files; `fcd_params`,
    when given, collects the FCD device's parameters of their vTypes, vehicles, trips and flows."""
    vtypes: dict[str, VTypeInfo] = {}
    distributions: set[str] = set()
    vehicles: set[str] = set()
    flows: set[str] = set()
    demand: list[DemandEntry] = []
    tags = ("vType", "vTypeDistribution", "vehicle", "trip", "flow", "carFollowing-IDM")
    for f in files:
        pending_delta: str | None = None
        for element in iter_elements(f, tags, includes=True):  # with the files it includes, as SUMO reads them
            tag = element.tag
            if fcd_params is not None and tag != "vTypeDistribution":
                for param in element.iterchildren("param"):
                    if param.get("key") in FCD_DEVICE_PARAMS:
                        fcd_params.append((str(f), f"{tag} {element.get('id', '')}".strip(), param.get("key"), param.get("value", "")))
            if tag == "carFollowing-IDM":
                pending_delta = element.get("delta")  # the enclosing vType ends after it
            elif tag == "vType":
                vid = element.get("id")
                if not vid:
                    raise ConfigError(str(f), "vType", "a vType without an id")
                model = element.get("carFollowModel", "Krauss")
                delta_text = element.get("delta") or pending_delta
                try:
                    delta = float(delta_text) if delta_text else SUMO_DEFAULT_IDM_DELTA
                except ValueError:
                    raise ConfigError(str(f), f"vType {vid}.delta", f"expected a number, got {delta_text!r}") from None
                if pending_delta is not None and element.get("carFollowModel") is None:
                    model = "IDM"
                vtypes[vid] = VTypeInfo(vid, model, delta, dict(element.attrib))
                pending_delta = None
            elif tag == "vTypeDistribution":
                if element.get("id"):
                    distributions.add(element.get("id"))
            elif tag in ("vehicle", "trip"):
                if element.get("id"):
                    vehicles.add(element.get("id"))
                    demand.append(DemandEntry(element.get("id"), element.get("type", "DEFAULT_VEHTYPE")))
            elif tag == "flow":
                if element.get("id"):
                    flows.add(element.get("id"))
                    demand.append(_flow_entry(element, f))
    return vtypes, distributions, KnownIds(frozenset(vehicles), frozenset(flows)), demand


def _flow_entry(element, path: Path) -> DemandEntry:
    fid = element.get("id")
    src = str(path)

    def num(name: str) -> float | None:
        text = element.get(name)
        if text is None:
            return None
        try:
            return parse_time_s(text, src, f"flow {fid}.{name}")
        except ConfigError:
            return None  # e.g. a distribution-valued period: size not known in advance

    period = num("period")
    vph = num("vehsPerHour") or num("perHour")
    if period is None and vph:
        period = 3600.0 / vph
    number = num("number")
    return DemandEntry(
        fid,
        element.get("type", "DEFAULT_VEHTYPE"),
        flow=True,
        begin_s=num("begin"),
        end_s=num("end"),
        number=int(number) if number is not None else None,
        period_s=period if period and period > 0 else None,
        per_second=element.get("probability") is not None,
    )
