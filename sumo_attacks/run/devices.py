"""SUMO's own measuring devices for a run: surrogate safety (SSM device) and energy (emission models).

- SSM: the attacked vehicles carry SUMO's SSM device (`has.ssm.device` in the routes), measuring TTC,
  DRAC and PET. Each equipped vehicle logs its encounters with the vehicles within
  `ssm_range_m` ahead AND behind, so the attacked vehicle behind its leader and its follower
  behind it are both covered without equipping the followers. Thresholds are set so that every
  encounter is logged with its per-step values (trajectories: needed to split the minimum TTC
  by phase), and the per-phase minimum TTC / maximum DRAC are taken over the pairs that involve
  an attacked vehicle (PET stays undefined on a single-lane ring: there is no crossing
  conflict). `ssm_vehicles="all"` equips every vehicle (min_ttc_fleet_s is then the fleet's);
  it costs ~1 s more per 120 s ring run, for ten times the output (measured in docs/beyond.md).
- Energy: SUMO's emission models evaluated for every vehicle at every step, taken from two
  extra FCD attributes (`fuel`, `electricity`; read live with the rest of the ring's FCD,
  sumo_attacks/run/live_fcd.py, and written into the FCD file when the run keeps one) rather than
  a per-step emission output: the same models and values, without a second multi-MB XML file. EV-ACC uses SUMO's
  electric-vehicle model (emission class Energy/..., the model the battery device uses;
  electricity in Wh/s, negative when recuperating), ICE-ACC and HDV the HBEFA4 petrol class
  (fuel in mg/s, converted with PETROL_DENSITY_G_PER_L). The ring is four straight 75 m edges,
  and SUMO's electric model charges a radial-drag term on the change of heading, which at the
  corners of that square makes spikes worth ~5x the whole driving energy; the paper's ring is a
  car-following idealisation without curvature, so `radialDragCoefficient` is set to 0 for
  electric vTypes (RADIAL_DRAG_COEFFICIENT).

Nothing here changes the vehicles' motion: the devices only measure (tests/test_devices_sumo.py
checks that the FCD trajectories are identical with and without them).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import numpy as np

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import Phase
from sumo_attacks.run.vehicle_energy import PETROL_DENSITY_G_PER_L, VehicleEnergy, vehicle_key as _vehicle_key  # noqa: F401
from sumo_attacks.run.scenario import Scenario
from sumo_attacks.run.outputs import METRICS_COLUMNS, csv_text, move_atomic, write_text_atomic
from sumo_attacks.sumo.demand import fleet_types
from sumo_attacks.sumo.vehicle_types import HUMAN_TYPE
from sumo_attacks.sumo.xmlsafe import iter_elements, parse

RADIAL_DRAG_COEFFICIENT = 0.0  # [-] SUMO's default is 0.1; see the module docstring
ELECTRIC_CLASS_PREFIXES = ("Energy", "MMPEVEM")
SSM_FILE = "ssm.xml"
EMISSION_FILE = "emissions.xml"  # only with Devices(energy_source="emission-output")
ENERGY_FILE = "energy.csv"
#: the FCD attributes the energy columns are computed from (added to the run's fcd.xml)
ENERGY_FCD_ATTRIBUTES = ("fuel", "electricity")
SSM_VEHICLES = ("attacked", "all")
ENERGY_SOURCES = ("fcd", "emission-output")

#: the columns appended to metrics.csv, after the existing ones
DEVICE_COLUMNS = (
    "min_ttc_s",  # minimum TTC, attacked vehicles behind their leaders and their followers behind them
    "max_drac_mps2",  # maximum DRAC, same pairs
    "min_ttc_fleet_s",  # minimum TTC over every following pair the SSM-equipped vehicles see
    "acc_kwh_per_100km",  # EV-ACC fleet: electricity per distance (empty without EVs)
    "acc_l_per_100km",  # ICE-ACC fleet: petrol per distance (empty without ICE-ACC)
    "hdv_l_per_100km",  # HDV fleet: petrol per distance
)
ENERGY_COLUMNS = ("phase", "vehicle_id", "vehicle_type", "distance_m", "electricity_kwh", "regenerated_kwh", "fuel_l", "kwh_per_100km", "l_per_100km")

# SUMO's SSM encounter types of two vehicles following each other on one lane
_FOLLOWING_TYPES = {"1", "2", "3"}
# the spans of a conflict that ssm_per_phase reads
_SPANS = frozenset({"timeSpan", "typeSpan", "TTCSpan", "DRACSpan"})


@dataclass(frozen=True)
class Devices:
    """Which devices a run carries; pass one to `run_scenario(..., devices=Devices())`."""

    ssm: bool = True
    energy: bool = True
    ssm_range_m: float = 100.0  # [m] how far the SSM device looks for encounters
    keep_files: bool = False  # also publish ssm.xml (and emissions.xml)
    ssm_vehicles: str = "attacked"  # "attacked": the attack's targets carry the device; "all": every vehicle
    energy_source: str = "fcd"  # "fcd": fuel/electricity FCD attributes; "emission-output": SUMO's emission output

    def __post_init__(self) -> None:
        if not (isinstance(self.ssm_range_m, (int, float)) and math.isfinite(self.ssm_range_m) and self.ssm_range_m > 0):
            raise ConfigError("devices", "ssm_range_m", f"expected a positive number of metres, got {self.ssm_range_m!r}")
        if self.ssm_vehicles not in SSM_VEHICLES:
            raise ConfigError("devices", "ssm_vehicles", f"expected one of {', '.join(SSM_VEHICLES)}, got {self.ssm_vehicles!r}")
        if self.energy_source not in ENERGY_SOURCES:
            raise ConfigError("devices", "energy_source", f"expected one of {', '.join(ENERGY_SOURCES)}, got {self.energy_source!r}")

    def describe(self) -> dict:
        return {"ssm": self.ssm, "energy": self.energy, "ssm_range_m": self.ssm_range_m,
                "ssm_vehicles": self.ssm_vehicles, "energy_source": self.energy_source}

    @classmethod
    def from_record(cls, record: dict) -> "Devices":
        """The Devices a run.json `devices` entry describes (keys missing from older runs take the defaults)."""
        known = ("ssm", "energy", "ssm_range_m", "ssm_vehicles", "energy_source")
        return cls(**{k: record[k] for k in known if k in record})

    def fcd_attributes(self) -> tuple[str, ...]:
        """Extra FCD attributes the run must write (the runner adds them to --fcd-output.attributes)."""
        return ENERGY_FCD_ATTRIBUTES if self.energy and self.energy_source == "fcd" else ()

    # before the run --------------------------------------------------------------------------
    def prepare_routes(self, routes: Path, attacked: Sequence[str] = ()) -> None:
        """Equip the attacked vehicles of a routes file with the SSM device (`has.ssm.device`) and
        add the energy-model parameters to its electric vTypes (in place).

        The SSM device is assigned in the routes, not with `--device.ssm.explicit`: libsumo keeps
        the explicit device list of the FIRST simulation of a process (SUMO 1.28, measured: a
        worker that ran a Scenario I run equipped vehicle 1 only in its next Scenario IV run)."""
        explicit = set(attacked) if self.ssm and self.ssm_vehicles == "attacked" else set()
        if not self.energy and not explicit:
            return
        tree = parse(routes)
        changed = False
        for vehicle in tree.getroot().iter("vehicle"):
            if vehicle.get("id") in explicit:
                vehicle.insert(0, vehicle.makeelement("param", {"key": "has.ssm.device", "value": "true"}))
                changed = True
        for vtype in tree.getroot().iter("vType") if self.energy else ():
            if not vtype.get("emissionClass", "").startswith(ELECTRIC_CLASS_PREFIXES):
                continue
            if any(p.get("key") == "radialDragCoefficient" for p in vtype.iter("param")):
                continue
            param = vtype.makeelement("param", {"key": "radialDragCoefficient", "value": repr(RADIAL_DRAG_COEFFICIENT)})
            vtype.append(param)
            changed = True
        if changed:
            tree.write(str(routes), encoding="utf-8", xml_declaration=False)

    def sumo_args(self, work: Path, attacked: Sequence[str] = ()) -> list[str]:
        args: list[str] = []
        # "attacked": the routes equip them (prepare_routes); "all": every vehicle
        equipped = ["--device.ssm.probability", "1", "--device.ssm.deterministic", "true"] if self.ssm_vehicles == "all" else []
        if self.ssm and (equipped or attacked):
            args += [
                *equipped,
                "--device.ssm.measures", "TTC DRAC PET",
                # log every encounter: TTC below 1e6 s, DRAC above 0, PET below 1e6 s
                "--device.ssm.thresholds", "1000000 0 1000000",
                "--device.ssm.trajectories", "true",
                "--device.ssm.range", f"{self.ssm_range_m:g}",
                "--device.ssm.file", str(work / SSM_FILE),
            ]
        if self.energy and self.energy_source == "emission-output":
            args += [
                "--device.emissions.probability", "1",
                "--device.emissions.deterministic", "true",
                "--emission-output", str(work / EMISSION_FILE),
                "--emission-output.attributes", "type,eclass,fuel,electricity,speed",
            ]
        return args

    # after the run ---------------------------------------------------------------------------
    def measure(self, work: Path, scenario: Scenario, step_length_s: float, first_collision_s: float | None, scan):
        """(the phase metrics, one dict of DEVICE_COLUMNS per phase, the per-vehicle energy rows).

        The metrics and, with energy from the FCD, the energy come from one pass over the run's FCD:
        `scan`, its live reading (sumo_attacks/run/live_fcd.py: fcd_scan.FcdScan, fed as it runs)."""
        metrics = scan.metrics(None, first_collision_s)
        per_vehicle = (scan.energy_records(electric_vehicle_types(scenario))
                       if self.energy and self.energy_source == "fcd" else None)
        rows, energy_rows = self.phase_columns(work, scenario, step_length_s, per_vehicle)
        return metrics, rows, energy_rows

    def phase_columns(self, work: Path, scenario: Scenario, step_length_s: float,
                      per_vehicle: list | None = None) -> tuple[list[dict], list[dict]]:
        """(one dict of DEVICE_COLUMNS per phase, the per-vehicle energy rows); `per_vehicle`: the
        energy records if already computed."""
        phases = scenario.phases
        rows = [{c: math.nan for c in DEVICE_COLUMNS} for _ in phases]
        energy_rows: list[dict] = []
        if self.ssm and (work / SSM_FILE).is_file():
            for row, ssm in zip(rows, ssm_per_phase(work / SSM_FILE, phases, scenario.attack.targets)):
                row.update(ssm)
        if self.energy:
            if per_vehicle is None:  # energy_source "emission-output" (with "fcd", measure() has them)
                per_vehicle = energy_per_vehicle(work / EMISSION_FILE, phases, step_length_s)
            energy_rows = [r.row() for r in per_vehicle]
            for i, phase in enumerate(phases):
                mine = [r for r in per_vehicle if r.phase == phase.name]
                rows[i]["acc_kwh_per_100km"] = _per_100km((r for r in mine if r.electric and r.vehicle_type != HUMAN_TYPE), "kwh")
                rows[i]["acc_l_per_100km"] = _per_100km((r for r in mine if not r.electric and r.vehicle_type != HUMAN_TYPE), "l")
                rows[i]["hdv_l_per_100km"] = _per_100km((r for r in mine if not r.electric and r.vehicle_type == HUMAN_TYPE), "l")
        return rows, energy_rows

    def publish(self, out_dir: Path, work: Path, energy_rows: list[dict]) -> None:
        if self.energy:
            write_text_atomic(out_dir / ENERGY_FILE, csv_text(ENERGY_COLUMNS, energy_rows))
        if self.keep_files:
            for name in (SSM_FILE, EMISSION_FILE):
                if (work / name).is_file():
                    move_atomic(work / name, out_dir / name)


# --------------------------------------------------------------------------- SSM


def _floats(text: str | None) -> list[float]:
    return [math.nan if v == "NA" else float(v) for v in (text or "").split()]


def _span(text: str | None, n: int | None = None) -> np.ndarray:
    """An SSM span's values as floats ("NA": NaN), cut or padded with NaN to n values."""
    text = text or ""
    # numpy's own text parser on SUMO's single-spaced spans (the same floats as float(), in a fraction
    # of the time); anything else, or a count that differs, goes through float() itself
    try:
        values = np.fromstring(text.replace("NA", "nan"), sep=" ") if text else np.empty(0)
    except ValueError:  # numpy refuses what it cannot read to the end; float() decides below
        values = None
    if values is None or text != text.strip() or values.size != (text.count(" ") + 1 if text else 0):
        values = np.array(_floats(text), dtype=float)
    if n is None or values.size == n:
        return values
    return np.concatenate((values[:n], np.full(max(0, n - values.size), np.nan)))


#: a larger SSM output goes through lxml's streaming parser (bounded memory) instead of one read
FAST_SSM_MAX_BYTES = 64 * 1024 * 1024
_ATTRIBUTE = re.compile(rb'\s([A-Za-z_]+)="([^"]*)"')
#: (span, its opening bytes, searched from the conflict's end): SUMO writes the time and type spans
#: first and the TTC and DRAC spans after the position vectors
_SPAN_OPENERS = tuple((tag, f"<{tag} values=\"".encode(), tag in ("TTCSpan", "DRACSpan"))
                      for tag in ("timeSpan", "typeSpan", "TTCSpan", "DRACSpan"))


def _ssm_conflicts_fast(path: Path) -> list[tuple[str | None, str | None, dict[str, str]]] | None:
    """(ego, foe, {span: values}) of every conflict, from one read of the file; None when the file is
    not plainly SUMO's own output (a doctype, an escaped character where it is read, no closing
    </SSMLog>, a conflict without attributes or without its end tag), which then goes through the safe XML parser
    (iter_elements): its errors and refusals stay the same. lxml tokenises the position vectors too,
    most of the file, which nothing here reads; this finds each conflict's spans with bytes.find
    (the first two from the conflict's start, the last two, written after the positions, from its end)."""
    if path.stat().st_size > FAST_SSM_MAX_BYTES:
        return None
    data = path.read_bytes()
    find, rfind = data.find, data.rfind
    root = find(b"<SSMLog")
    if (root < 0 or b"<!DOCTYPE" in data[:root] or not data[-64:].rstrip().endswith(b"</SSMLog>")
            or b"<conflict>" in data):  # SUMO's conflicts all carry attributes: one without is not its layout
        return None
    out = []
    start = find(b"<conflict ", root)
    while start >= 0:
        head = find(b">", start)
        end = find(b"</conflict>", head)
        if head < 0 or end < 0:
            return None
        attributes = dict(_ATTRIBUTE.findall(data, start + 9, head))
        spans = {}
        for tag, opener, backwards in _SPAN_OPENERS:
            at = rfind(opener, head, end) if backwards else find(opener, head, end)
            if at >= 0:
                begin = at + len(opener)
                close = find(b'"', begin, end)
                if close < 0:
                    return None
                spans[tag] = data[begin:close].decode()
        if b"&" in data[start:head] or any("&" in v for v in spans.values()):
            return None
        ego, foe = attributes.get(b"ego"), attributes.get(b"foe")
        out.append((None if ego is None else ego.decode(), None if foe is None else foe.decode(), spans))
        start = find(b"<conflict ", end)
    return out


def _ssm_conflicts(path: Path) -> Iterator[tuple[str | None, str | None, dict[str, str]]]:
    """(ego, foe, {span: values}) of every conflict of an SSM output, in file order."""
    path = Path(path)
    fast = _ssm_conflicts_fast(path) if path.is_file() else None
    if fast is not None:
        yield from fast
        return
    for conflict in iter_elements(path, ("conflict",)):  # each conflict's spans, not the positions
        yield conflict.get("ego"), conflict.get("foe"), {child.tag: child.get("values") for child in conflict if child.tag in _SPANS}


def ssm_per_phase(path: Path, phases: Sequence[Phase], attacked: Iterable[str]) -> list[dict]:
    """Per phase: min TTC and max DRAC of the pairs with an attacked vehicle, and the fleet min TTC."""
    attacked = set(attacked)
    min_ttc = [math.inf] * len(phases)
    max_drac = [-math.inf] * len(phases)
    fleet_ttc = [math.inf] * len(phases)
    for ego, foe, spans in _ssm_conflicts(path):  # each conflict's spans as arrays
        involved = ego in attacked or foe in attacked
        times = _span(spans.get("timeSpan"))
        n = times.size
        types = (spans.get("typeSpan") or "").split()[:n]
        following = np.zeros(n, dtype=bool)
        following[:len(types)] = np.fromiter(map(_FOLLOWING_TYPES.__contains__, types), dtype=bool, count=len(types))
        ttcs, dracs = _span(spans.get("TTCSpan"), n), _span(spans.get("DRACSpan"), n)
        for i, phase in enumerate(phases):
            inside = following & (phase.start_s <= times) & (times < phase.end_s)
            ttc = ttcs[inside & ~np.isnan(ttcs)]
            if ttc.size:
                fleet_ttc[i] = min(fleet_ttc[i], float(ttc.min()))
                if involved:
                    min_ttc[i] = min(min_ttc[i], float(ttc.min()))
            drac = dracs[inside & ~np.isnan(dracs)]
            if involved and drac.size:
                max_drac[i] = max(max_drac[i], float(drac.max()))
    return [
        {
            "min_ttc_s": _finite_or_nan(min_ttc[i]),
            "max_drac_mps2": _finite_or_nan(max_drac[i]),
            "min_ttc_fleet_s": _finite_or_nan(fleet_ttc[i]),
        }
        for i in range(len(phases))
    ]


def _finite_or_nan(x: float) -> float:
    return x if math.isfinite(x) else math.nan


# --------------------------------------------------------------------------- energy


def electric_vehicle_types(scenario: Scenario) -> frozenset[str]:
    """The vType ids of a ring scenario's electric vehicles."""
    return frozenset(t.type_id for t in fleet_types(scenario).values() if t.emission_class.startswith(ELECTRIC_CLASS_PREFIXES))


class _EnergyAccumulator:
    """Per phase and vehicle: distance, net electricity, recuperation and fuel from per-step rates.

    SUMO gives rates (Wh/s, mg/s) for the step that ends at each timestep; a step contributes
    rate x step length, and its distance is the new speed x step length (SUMO's Euler update).
    """

    def __init__(self, phases: Sequence[Phase], step_length_s: float):
        self.phases = tuple(phases)
        self.dt = step_length_s
        self.acc: dict[tuple[int, str], VehicleEnergy] = {}
        self._time_s: float | None = None
        self._in: list[int] = []

    def add(self, time_s: float, vid: str, vtype: str, electric: bool, speed: float, electricity: float, fuel: float) -> None:
        if time_s != self._time_s:  # a new timestep: the phases it falls in
            self._time_s = time_s
            self._in = [i for i, phase in enumerate(self.phases) if phase.contains(time_s)] if time_s > 0.0 else []
        dt = self.dt
        for i in self._in:  # t = 0: vehicles inserted, nothing driven yet
            rec = self.acc.get((i, vid))
            if rec is None:
                rec = self.acc[(i, vid)] = VehicleEnergy(self.phases[i].name, vid, vtype, electric)
            rec.distance_m += speed * dt
            rec.electricity_wh += electricity * dt
            if electricity < 0.0:
                rec.regenerated_wh -= electricity * dt
            rec.fuel_mg += fuel * dt

    def result(self) -> list[VehicleEnergy]:
        order = {p.name: i for i, p in enumerate(self.phases)}
        return sorted(self.acc.values(), key=lambda r: (order[r.phase], _vehicle_key(r.vehicle_id)))


def _rate(text: str | None) -> float:
    return float(text) if text else 0.0


def energy_per_vehicle(path: Path, phases: Sequence[Phase], step_length_s: float,
                       electric_types: Iterable[str] | None = None) -> list[VehicleEnergy]:
    """Per phase and vehicle: distance, net electricity, recuperation and fuel, streamed from an
    FCD file with the `fuel` and `electricity` attributes (electric_types: the vType ids of the
    electric vehicles) or from SUMO's emission output (electric_types None: its `eclass`)."""
    electric_types = None if electric_types is None else frozenset(electric_types)
    energy = _EnergyAccumulator(phases, step_length_s)
    time_text, time_s = None, 0.0
    for element in iter_elements(Path(path), ("vehicle",)):
        parent = element.getparent()
        text = parent.get("time") if parent is not None and parent.tag == "timestep" else None
        if text is None:
            continue
        if text != time_text:
            time_text, time_s = text, float(text)
        get = element.get
        vtype = get("type", "")
        electric = vtype in electric_types if electric_types is not None else get("eclass", "").startswith(ELECTRIC_CLASS_PREFIXES)
        energy.add(time_s, get("id", ""), vtype, electric, _rate(get("speed")), _rate(get("electricity")), _rate(get("fuel")))
    return energy.result()


def _per_100km(records: Iterable[VehicleEnergy], unit: str) -> float:
    records = list(records)
    km = sum(r.distance_m for r in records) / 1000.0
    if not records or km <= 0.0:
        return math.nan
    total = sum(r.electricity_wh / 1000.0 for r in records) if unit == "kwh" else sum(r.fuel_l for r in records)
    return total / km * 100.0


# --------------------------------------------------------------------------- metrics.csv


def metrics_csv_with_devices(metrics, device_rows: list[dict]) -> str:
    """metrics.csv with the existing columns first, unchanged, then DEVICE_COLUMNS."""
    rows = [{**m.row(), **extra} for m, extra in zip(metrics, device_rows)]
    return csv_text(METRICS_COLUMNS + DEVICE_COLUMNS, rows)
