"""Which vehicles of a general SUMO network are attacked: the `--targets SPEC` text and its matching.

SPEC is a comma-separated list of clauses; a vehicle is targeted when it meets every clause:

    ids:veh1,veh2          the vehicle's id is one of these (a token without `KEY:` continues ids)
    type:TYPEID            the vehicle's vType id is TYPEID (the concrete type SUMO drew)
    fraction:0.05          a seeded random draw keeps this share of the vehicles meeting the rest
    fraction:0.1,type:ICE-ACC   10 % of the vehicles of type ICE-ACC
    param                  the vehicle, or its vType, has <param key="sumo-attacks.target" value="true"/>
    param:KEY              the same with another parameter key (value true, 1 or yes)

The draw is decided per vehicle from (seed, vehicle id) alone, when the vehicle appears: the
same vehicles are drawn whatever the order they depart in, with or without an attack, and on
either backend, so an attacked run and its baseline target the same vehicles. The share is
therefore a probability per vehicle, not an exact count.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from typing import Iterable

from sumo_attacks.core.errors import ConfigError

KEYS = ("ids", "type", "fraction", "param")
SPEC_HELP = "expected ids:ID[,ID...], type:TYPEID, fraction:F, param[:KEY] or a combination such as fraction:0.1,type:ICE-ACC"
#: the SUMO parameter (on a vehicle or vType) that marks a target, for the `param` clause
TARGET_PARAM_KEY = "sumo-attacks.target"
TRUE_VALUES = ("true", "1", "yes")


@dataclass(frozen=True)
class TargetSpec:
    ids: frozenset[str] | None = None
    type_id: str | None = None
    fraction: float | None = None
    seed: int = 0
    text: str = ""
    param_key: str | None = None  # `param`: targeted when this vehicle/vType parameter is true

    @property
    def needs_type(self) -> bool:
        return self.type_id is not None

    def drawn(self, vehicle_id: str) -> bool:
        """The seeded per-vehicle draw of `fraction:` (True when there is no fraction clause)."""
        if self.fraction is None:
            return True
        digest = hashlib.sha256(f"{self.seed}:{vehicle_id}".encode()).digest()
        u = int.from_bytes(digest[:8], "big") / 2.0**64  # uniform in [0, 1)
        return u < self.fraction

    def matches(self, vehicle_id: str, type_id: str | None = None, param_value: str | None = None) -> bool:
        if self.param_key is not None and (param_value or "").strip().lower() not in TRUE_VALUES:
            return False
        if self.ids is not None and vehicle_id not in self.ids:
            return False
        if self.type_id is not None and type_id != self.type_id:
            return False
        return self.drawn(vehicle_id)

    def with_seed(self, seed: int) -> "TargetSpec":
        return TargetSpec(self.ids, self.type_id, self.fraction, seed, self.text, self.param_key)

    def validate(self, known_types: Iterable[str] | None, known_ids: "KnownIds | None", source: str) -> None:
        """A type not among the network's vTypes, or ids not in its route files, is bad input."""
        if self.type_id is not None and known_types is not None:
            types = set(known_types)
            if self.type_id not in types:
                listed = ", ".join(sorted(types)) or "none"
                raise ConfigError("--targets", self.text, f"vType {self.type_id!r} is not defined in {source} (vTypes: {listed})")
        if self.ids is not None and known_ids is not None:
            missing = sorted(i for i in self.ids if not known_ids.contains(i))
            if missing:
                raise ConfigError("--targets", self.text, f"vehicle(s) {', '.join(missing)} not in the route files of {source}")


@dataclass(frozen=True)
class KnownIds:
    """The vehicle ids a route file set can produce: explicit vehicles/trips and flow-generated `FLOW.N`."""

    vehicles: frozenset[str]
    flows: frozenset[str]

    def contains(self, vehicle_id: str) -> bool:
        if vehicle_id in self.vehicles:
            return True
        flow, dot, index = vehicle_id.rpartition(".")
        return bool(dot) and flow in self.flows and index.isdigit()


def parse_targets(text: str, seed: int = 0) -> TargetSpec:
    clauses: dict[str, list[str]] = {}
    current: str | None = None
    for token in (t.strip() for t in text.split(",")):
        key, sep, value = token.partition(":")
        if token == "param":
            key, sep, value = "param", ":", TARGET_PARAM_KEY
        if sep and key in KEYS:
            if key in clauses:
                raise ConfigError("--targets", text, f"clause {key}: given twice")
            current = key
            clauses[key] = [value.strip()] if value.strip() else []
        elif current == "ids" and token:
            clauses["ids"].append(token)
        else:
            raise ConfigError("--targets", text, SPEC_HELP)
    if not clauses:
        raise ConfigError("--targets", text, SPEC_HELP)
    ids = type_id = fraction = param_key = None
    if "param" in clauses:
        if len(clauses["param"]) != 1:
            raise ConfigError("--targets", text, "param: needs one parameter key (or none: sumo-attacks.target)")
        param_key = clauses["param"][0]
    if "ids" in clauses:
        if not clauses["ids"]:
            raise ConfigError("--targets", text, "ids: needs at least one vehicle id")
        seen: set[str] = set()
        for vid in clauses["ids"]:
            if vid in seen:  # as on the ring (`vehicle 1 is listed twice`): a typo, not a second target
                raise ConfigError("--targets", text, f"ids: vehicle {vid!r} is listed twice")
            seen.add(vid)
        ids = frozenset(clauses["ids"])
    if "type" in clauses:
        if len(clauses["type"]) != 1:
            raise ConfigError("--targets", text, "type: needs one vType id")
        type_id = clauses["type"][0]
    if "fraction" in clauses:
        try:
            (value,) = clauses["fraction"]
            fraction = float(value)
        except ValueError:
            raise ConfigError("--targets", text, "fraction: needs a number in (0, 1]") from None
        if not (math.isfinite(fraction) and 0 < fraction <= 1):
            raise ConfigError("--targets", text, f"fraction: needs a number in (0, 1], got {fraction:g}")
    return TargetSpec(ids, type_id, fraction, seed, text, param_key)


class TargetSelector:
    """Decides, as each vehicle appears, whether it is a target, and remembers the ones it chose."""

    def __init__(self, spec: TargetSpec):
        self.spec = spec
        self.matched: list[str] = []
        self.seen = 0
        self.listed_seen: set[str] = set()  # the vehicles of an `ids:` clause that appeared (targeted or not)

    def __call__(self, vehicle_id: str, session) -> bool:
        self.seen += 1
        spec = self.spec
        if spec.ids is not None:
            if vehicle_id not in spec.ids:
                return False
            self.listed_seen.add(vehicle_id)
        if not spec.drawn(vehicle_id):
            return False
        type_id = session.vehicle_type(vehicle_id) if spec.needs_type else None
        param_value = session.target_parameter(vehicle_id, spec.param_key) if spec.param_key is not None else None
        if not spec.matches(vehicle_id, type_id, param_value):
            return False
        self.matched.append(vehicle_id)
        return True


#: a vehicle number of the ring (int() would also take "1_0", "+1" or "١")
_VEHICLE_NUMBER = re.compile(r"\s*\d+\s*", re.ASCII)


def parse_ring_targets(text: str) -> list[int]:
    """`ids:1,5,6` on the paper's ring, whose vehicles are numbered 1..N."""
    kind, sep, rest = text.partition(":")
    if kind != "ids" or not sep or not rest:
        raise ConfigError("--targets", text, "expected ids:ID[,ID...] on a ring scenario, e.g. ids:1,5,6")
    out = []
    for item in rest.split(","):
        try:
            if not _VEHICLE_NUMBER.fullmatch(item):
                raise ValueError(item)
            out.append(int(item))
        except ValueError:
            raise ConfigError("--targets", text, f"vehicle id {item!r} is not a vehicle number of the ring") from None
    return out
