"""SUMO's FCD written as CSV (`--fcd-output fcd.csv[.gz]`), read vectorised in one streaming pass.

The per-phase metrics (sumo_attacks/run/metrics.py defines them) and the per-vehicle energy
(sumo_attacks/run/devices.py) come from per-(phase, vehicle) count, mean and sum of squared
deviations: each record batch of the CSV (pyarrow.csv, BLOCK_SIZE bytes) is reduced with
np.bincount and merged into the running arrays with Chan, Golub and LeVeque's pairwise update,
the batch form of Welford's. Memory is O(batch + vehicles), flat in run length. The numbers equal
the streaming XML reader's (PhaseAccumulator) to rounding (tests/test_fcd_csv_sumo.py).

SUMO's CSV FCD: `;`-separated, a header line (`timestep_time;vehicle_id;vehicle_speed;...`),
rows in time order, `-1` as leaderGap and an empty leaderID where no leader is in range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv

from sumo_attacks.core.errors import ConfigError

#: CSV bytes per record batch: peak memory of the reader is a few tens of these (measured in the
#: prototype of issue 12: 512 KiB -> about 17 MiB of Arrow buffers, flat in run length)
BLOCK_SIZE = 512 << 10
#: rows reduced together (see `scan`): about 3 MB of arrays
CHUNK_ROWS = 1 << 16
MIN_SPEED_FOR_THW_MPS = 0.1  # as sumo_attacks.run.metrics

TIME, ID, TYPE, SPEED, POS, LANE = "timestep_time", "vehicle_id", "vehicle_type", "vehicle_speed", "vehicle_pos", "vehicle_lane"
LEADER, GAP, FUEL, ELECTRICITY = "vehicle_leaderID", "vehicle_leaderGap", "vehicle_fuel", "vehicle_electricity"
_NUMBERS = (TIME, SPEED, POS, GAP, FUEL, ELECTRICITY)
_STRINGS = (ID, TYPE, LEADER, LANE)


def is_csv(path: Path) -> bool:
    """Whether an FCD path is SUMO's CSV form (`.csv` or `.csv.gz`) rather than XML."""
    name = Path(path).name
    return name.endswith(".csv") or name.endswith(".csv.gz")


def _header(path: Path) -> list[str]:
    if str(path).endswith(".gz"):
        import gzip

        with gzip.open(path, "rt", encoding="utf-8") as f:
            return f.readline().rstrip("\r\n").split(";")
    with Path(path).open("r", encoding="utf-8") as f:
        return f.readline().rstrip("\r\n").split(";")


def open_batches(path: Path, columns: Sequence[str], *, block_size: int = BLOCK_SIZE, optional: Sequence[str] = ()):
    """A pyarrow CSV stream reader of `columns` (ids as dictionaries) and those `optional` ones present."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "", "FCD file not found")
    header = _header(path)
    missing = [c for c in columns if c not in header]
    if missing:
        raise ConfigError(str(path), missing[0], f"FCD CSV lacks this column (has {', '.join(header)})")
    wanted = list(columns) + [c for c in optional if c in header and c not in columns]
    types = {c: pa.float64() for c in _NUMBERS} | {c: pa.dictionary(pa.int32(), pa.string()) for c in _STRINGS}
    source = pa.input_stream(str(path), compression="gzip" if path.name.endswith(".gz") else None)
    try:
        return pacsv.open_csv(
            source,
            read_options=pacsv.ReadOptions(block_size=block_size, use_threads=False),
            parse_options=pacsv.ParseOptions(delimiter=";"),
            convert_options=pacsv.ConvertOptions(include_columns=wanted, column_types={c: types[c] for c in wanted if c in types},
                                                 strings_can_be_null=False, quoted_strings_can_be_null=False),
        )
    except pa.ArrowInvalid as exc:
        raise ConfigError(str(path), "", f"not a readable FCD CSV ({exc})") from None


def _batches(path: Path, columns: Sequence[str], block_size: int, optional: Sequence[str] = ()) -> Iterator[pa.RecordBatch]:
    """Record batches in time order (checked: the metrics assume nothing about order, energy does)."""
    last = -math.inf
    reader = open_batches(path, columns, block_size=block_size, optional=optional)
    while True:
        try:
            batch = reader.read_next_batch()
        except StopIteration:
            return
        except pa.ArrowInvalid as exc:
            raise ConfigError(str(path), "", f"malformed FCD CSV ({exc})") from None
        if batch.num_rows == 0:
            continue
        t = _floats(batch, TIME)
        if t[0] < last or np.any(t[1:] < t[:-1]):
            raise ConfigError(str(path), TIME, "timesteps are not in time order")
        last = t[-1]
        yield batch


def _values(array: pa.Array, dtype) -> np.ndarray:
    """A primitive Arrow array as numpy, nulls as NaN. Read from its buffers: pyarrow's to_numpy
    imports pandas (0.3 s of a run's start-up) although nothing here needs it."""
    n, offset = len(array), array.offset
    values = np.frombuffer(array.buffers()[1], dtype=dtype, count=offset + n)[offset:]
    if array.null_count:
        bits = np.unpackbits(np.frombuffer(array.buffers()[0], dtype=np.uint8), bitorder="little")[offset:offset + n]
        values = np.where(bits.astype(bool), values, np.nan)
    return values


def _floats(batch: pa.RecordBatch, name: str) -> np.ndarray:
    return _values(batch.column(name), np.float64)


def _indices(column) -> np.ndarray:
    return _values(column.indices, np.int32)


class _Moments:
    """Per-vehicle count, mean and M2 of one quantity in one phase, grown as vehicles appear."""

    __slots__ = ("n", "mean", "m2")

    def __init__(self) -> None:
        self.n = np.zeros(0, dtype=np.int64)
        self.mean = np.zeros(0)
        self.m2 = np.zeros(0)

    def grow(self, size: int) -> None:
        extra = size - self.n.size
        if extra > 0:
            self.n = np.concatenate([self.n, np.zeros(extra, dtype=np.int64)])
            self.mean = np.concatenate([self.mean, np.zeros(extra)])
            self.m2 = np.concatenate([self.m2, np.zeros(extra)])

    def add(self, codes: np.ndarray, x: np.ndarray, size: int) -> None:
        self.grow(size)
        if codes.size == 0:
            return
        nb = np.bincount(codes, minlength=size)
        hit = nb > 0
        mb = np.zeros(size)
        mb[hit] = np.bincount(codes, weights=x, minlength=size)[hit] / nb[hit]
        d = x - mb[codes]  # two passes inside the batch: no sum of squares minus square of sums
        m2b = np.bincount(codes, weights=d * d, minlength=size)
        na, nh = self.n[hit].astype(np.float64), nb[hit].astype(np.float64)
        n = na + nh
        delta = mb[hit] - self.mean[hit]
        self.mean[hit] += delta * (nh / n)
        self.m2[hit] += m2b[hit] + delta * delta * (na * nh / n)
        self.n[hit] += nb[hit]


class _VehicleIndex:
    """One integer code per vehicle id across batches (ids matched in Arrow, new ones added)."""

    def __init__(self) -> None:
        self.ids: list[str] = []
        self._known = pa.nulls(0, type=pa.string())  # not pa.array: that imports pandas (0.3 s) to check its argument

    def codes(self, column) -> np.ndarray:
        names = column.dictionary
        found = pc.index_in(names, value_set=self._known)
        if found.null_count:
            new = pc.filter(names, pc.is_null(found))
            self.ids.extend(new.to_pylist())
            self._known = pa.concat_arrays([self._known, new.cast(pa.string())])
            found = pc.index_in(names, value_set=self._known)
        lut = np.array(found.to_pylist(), dtype=np.int64)
        return lut[_indices(column)]


def phase_mask(t: np.ndarray, phase) -> np.ndarray:
    """The samples a phase takes: start <= t < end, and inside one of its windows if it has them."""
    windows = getattr(phase, "windows", None)
    if windows is None:
        return (t >= phase.start_s) & (t < phase.end_s)
    mask = np.zeros(t.shape, dtype=bool)
    for a, b in windows:
        mask |= (t >= a) & (t < b)
    return mask & (t >= phase.start_s) & (t < phase.end_s)


def _gap(batch: pa.RecordBatch) -> tuple[np.ndarray, np.ndarray]:
    """(gap, has_gap): SUMO's -1 without a leader id is no gap (as sumo_attacks.sumo.fcd._gap_m)."""
    gap = _floats(batch, GAP)
    leader = batch.column(LEADER)
    empty = np.array([name == "" for name in leader.dictionary.to_pylist()], dtype=bool)
    no_leader = empty[_indices(leader)] if empty.size else np.ones(gap.size, dtype=bool)
    return gap, np.isfinite(gap) & ~((gap < 0) & no_leader)


@dataclass
class _Energy:
    """Per phase: per-vehicle distance, electricity, regenerated and fuel sums, and first type."""

    distance_m: np.ndarray
    electricity_wh: np.ndarray
    regenerated_wh: np.ndarray
    fuel_mg: np.ndarray
    seen: np.ndarray
    types: list

    @classmethod
    def empty(cls) -> "_Energy":
        return cls(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool), [])

    def grow(self, size: int) -> None:
        extra = size - self.seen.size
        if extra > 0:
            for name in ("distance_m", "electricity_wh", "regenerated_wh", "fuel_mg"):
                setattr(self, name, np.concatenate([getattr(self, name), np.zeros(extra)]))
            self.seen = np.concatenate([self.seen, np.zeros(extra, dtype=bool)])
            self.types.extend([None] * extra)


class FcdScan:
    """Per phase and vehicle: moments of speed, gap and THW (and energy sums), from one pass."""

    def __init__(self, phases: Sequence, step_length_s: float | None = None):
        self.phases = tuple(phases)
        self.step_length_s = step_length_s
        self.vehicles = _VehicleIndex()
        self.types = _VehicleIndex()
        self.speed = [_Moments() for _ in self.phases]
        self.gap = [_Moments() for _ in self.phases]
        self.thw = [_Moments() for _ in self.phases]
        self.energy = [_Energy.empty() for _ in self.phases] if step_length_s is not None else None

    def columns(self, batch: pa.RecordBatch) -> dict[str, np.ndarray]:
        """The batch as plain arrays (vehicle and type ids as global codes)."""
        gap, has_gap = _gap(batch)
        out = {"t": _floats(batch, TIME), "code": self.vehicles.codes(batch.column(ID)), "speed": _floats(batch, SPEED),
               "gap": gap, "has_gap": has_gap}
        if self.energy is not None:
            names = batch.schema.names
            n = batch.num_rows
            out["type"] = self.types.codes(batch.column(TYPE))
            out["electricity"] = np.nan_to_num(_floats(batch, ELECTRICITY)) if ELECTRICITY in names else np.zeros(n)
            out["fuel"] = np.nan_to_num(_floats(batch, FUEL)) if FUEL in names else np.zeros(n)
        ids = batch.column(ID)
        empty = np.array([name == "" for name in ids.dictionary.to_pylist()], dtype=bool)
        if empty.any():  # a timestep without any vehicle is one row with an empty id (SUMO's CSV)
            keep = ~empty[_indices(ids)]
            out = {k: v[keep] for k, v in out.items()}
        return out

    def add(self, rows: dict[str, np.ndarray]) -> None:
        """One chunk of rows (FcdScan.columns, possibly concatenated)."""
        t, codes, speed, gap, has_gap = rows["t"], rows["code"], rows["speed"], rows["gap"], rows["has_gap"]
        size = len(self.vehicles.ids)
        for i, phase in enumerate(self.phases):
            sel = phase_mask(t, phase)
            c, v = codes[sel], speed[sel]
            self.speed[i].add(c, v, size)
            hg = has_gap[sel]
            cg, g, vg = c[hg], gap[sel][hg], v[hg]
            self.gap[i].add(cg, g, size)
            moving = vg > MIN_SPEED_FOR_THW_MPS
            self.thw[i].add(cg[moving], g[moving] / vg[moving], size)
            if self.energy is not None:
                self._add_energy(self.energy[i], rows, sel & (t > 0.0), size)

    def _add_energy(self, acc: _Energy, rows, sel, size) -> None:
        """As devices._EnergyAccumulator: a step adds rate x dt, its distance new speed x dt; t = 0 drives nothing."""
        acc.grow(size)
        if not sel.any():
            return
        dt = self.step_length_s
        c, e, f = rows["code"][sel], rows["electricity"][sel], rows["fuel"][sel]
        acc.distance_m += np.bincount(c, weights=rows["speed"][sel] * dt, minlength=size)
        acc.electricity_wh += np.bincount(c, weights=e * dt, minlength=size)
        acc.regenerated_wh += np.bincount(c, weights=np.where(e < 0.0, -e * dt, 0.0), minlength=size)
        acc.fuel_mg += np.bincount(c, weights=f * dt, minlength=size)
        acc.seen[c] = True
        first_codes, first = np.unique(c, return_index=True)  # the type of a vehicle's first row in the phase
        for code, k in zip(first_codes.tolist(), rows["type"][sel][first].tolist()):
            if acc.types[code] is None:
                acc.types[code] = self.types.ids[k]

    def metrics(self, vehicles: Iterable[str] | None = None, first_collision_s: float | None = None) -> list:
        """PhaseMetrics as PhaseAccumulator(phases, vehicles).result(first_collision_s) gives them."""
        from sumo_attacks.run.metrics import PhaseMetrics

        size = len(self.vehicles.ids)
        if vehicles is None:
            member = np.ones(size, dtype=bool)
        else:
            wanted = set(vehicles)
            member = np.fromiter((vid in wanted for vid in self.vehicles.ids), dtype=bool, count=size)
        out = []
        for i, phase in enumerate(self.phases):
            sp, gp, th = self.speed[i], self.gap[i], self.thw[i]
            for m in (sp, gp, th):
                m.grow(size)
            vs, vg, vt = member & (sp.n > 0), member & (gp.n > 0), member & (th.n > 0)
            out.append(PhaseMetrics(
                phase=phase.name, start_s=phase.start_s, end_s=phase.end_s,
                v_avg_mps=_mean(sp.mean[vs]),
                vsd_mean_mps=_mean(np.sqrt(sp.m2[vs] / sp.n[vs])),
                ssd_mean_m=_mean(np.sqrt(gp.m2[vg] / gp.n[vg])),
                thw_mean_s=_mean(th.mean[vt]),
                vehicles=int(vs.sum()),
                valid=first_collision_s is None or phase.end_s <= first_collision_s,
            ))
        return out

    def energy_records(self, electric_types: Iterable[str]) -> list:
        """devices.VehicleEnergy per phase and vehicle, in energy_per_vehicle's order."""
        from sumo_attacks.run.devices import VehicleEnergy, _vehicle_key

        electric_types = frozenset(electric_types)
        ids = self.vehicles.ids
        out = []
        for phase, acc in zip(self.phases, self.energy or ()):
            for code in np.flatnonzero(acc.seen).tolist():
                vtype = acc.types[code] or ""
                out.append(VehicleEnergy(phase.name, ids[code], vtype, vtype in electric_types, float(acc.distance_m[code]),
                                         float(acc.electricity_wh[code]), float(acc.regenerated_wh[code]), float(acc.fuel_mg[code])))
        order = {p.name: i for i, p in enumerate(self.phases)}
        out.sort(key=lambda r: (order[r.phase], _vehicle_key(r.vehicle_id)))
        return out


def _mean(x: np.ndarray) -> float:
    x = x[~np.isnan(x)]
    return float(x.sum() / x.size) if x.size else math.nan  # sum/len, as metrics._mean


def scan(path: Path, phases: Sequence, *, step_length_s: float | None = None, block_size: int = BLOCK_SIZE,
         chunk_rows: int = CHUNK_ROWS) -> FcdScan:
    """One pass over an FCD CSV; with step_length_s also the energy sums (needs `type`, reads `fuel`, `electricity`).

    Rows are reduced in chunks of exactly chunk_rows rows (not per record batch, whose size in rows
    depends on the columns' width), so the rounding of the sums depends on the rows only: two FCD
    files of one run with different columns give identical numbers."""
    result = FcdScan(phases, step_length_s)
    columns = [TIME, ID, SPEED, LEADER, GAP] + ([TYPE] if step_length_s is not None else [])
    optional = (FUEL, ELECTRICITY) if step_length_s is not None else ()
    pending: list[dict] = []
    count = 0
    for batch in _batches(path, columns, block_size, optional):
        pending.append(result.columns(batch))
        count += batch.num_rows
        if count >= chunk_rows:
            rows = {k: np.concatenate([p[k] for p in pending]) for k in pending[0]}
            cut = count - count % chunk_rows
            for a in range(0, cut, chunk_rows):
                result.add({k: v[a:a + chunk_rows] for k, v in rows.items()})
            pending = [{k: v[cut:] for k, v in rows.items()}]
            count -= cut
    if count:
        result.add({k: np.concatenate([p[k] for p in pending]) for k in pending[0]})
    return result


def iter_samples(path: Path, *, block_size: int = BLOCK_SIZE):
    """Every row of an FCD CSV as sumo_attacks.sumo.fcd.FcdSample, in file order (for figures and tools)."""
    from sumo_attacks.sumo.fcd import FcdSample

    for batch in _batches(path, [TIME, ID, SPEED], block_size, optional=(TYPE, LEADER, GAP, POS, LANE)):
        names = batch.schema.names
        n = batch.num_rows
        t, speed = _floats(batch, TIME).tolist(), _floats(batch, SPEED).tolist()
        ids = batch.column(ID).to_pylist()
        types = batch.column(TYPE).to_pylist() if TYPE in names else [""] * n
        lanes = batch.column(LANE).to_pylist() if LANE in names else [""] * n
        pos = _floats(batch, POS).tolist() if POS in names else [None] * n
        if GAP in names and LEADER in names:
            gap, has = _gap(batch)
            gaps = [g if h else None for g, h in zip(gap.tolist(), has.tolist())]
        else:
            gaps = [None] * n
        for k in range(n):
            if not ids[k]:
                continue  # a timestep without any vehicle (SUMO writes one row with an empty id)
            p = pos[k]
            yield FcdSample(t[k], ids[k], types[k], speed[k], gaps[k], None if p is None or p != p else p, lanes[k])
