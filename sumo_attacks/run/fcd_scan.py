"""The paper's metrics and the per-vehicle energy over a CSV FCD, vectorised in one streaming pass.

The per-phase metrics (sumo_attacks/run/metrics.py defines them) and the per-vehicle energy
(sumo_attacks/run/devices.py) come from per-(phase, vehicle) count, mean and sum of squared
deviations: each record batch of the CSV (sumo_attacks/sumo/fcd_csv.py) is reduced with
np.bincount and merged into the running arrays with Chan, Golub and LeVeque's pairwise update,
the batch form of Welford's. Memory is O(batch + vehicles), flat in run length. The numbers equal
the streaming XML reader's (PhaseAccumulator) to rounding (tests/test_fcd_csv_sumo.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from sumo_attacks.run.metrics import PhaseMetrics
from sumo_attacks.run.vehicle_energy import VehicleEnergy, vehicle_key as _vehicle_key
from sumo_attacks.sumo.fcd_csv import (
    ACCELERATION, BLOCK_SIZE, CHUNK_ROWS, ELECTRICITY, FUEL, GAP, ID, LEADER, MIN_SPEED_FOR_THW_MPS, SPEED, TIME, TYPE, _batches,
    _floats, _gap, _indices, vehicle_rows,
)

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

    def __init__(self, phases: Sequence, step_length_s: float | None = None, acceleration: bool = False):
        self.phases = tuple(phases)
        # per timestep, the lowest acceleration of any vehicle (the severity's peak deceleration)
        self._accel_times: list[np.ndarray] | None = [] if acceleration else None
        self._accel_mins: list[np.ndarray] = []
        self._accel_read = False  # the file had the acceleration column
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
        if self._accel_times is not None and ACCELERATION in batch.schema.names:
            out["accel"] = _floats(batch, ACCELERATION)  # add() notes that the accelerations were read
        keep = vehicle_rows(batch)  # not a timestep without vehicles, nor a person or container
        if not keep.all():
            out = {k: v[keep] for k, v in out.items()}
        return out

    def add(self, rows: dict[str, np.ndarray]) -> None:
        """One chunk of rows (FcdScan.columns, possibly concatenated)."""
        t, codes, speed, gap, has_gap = rows["t"], rows["code"], rows["speed"], rows["gap"], rows["has_gap"]
        size = len(self.vehicles.ids)
        if "accel" in rows:
            self._accel_read = True
            a = rows["accel"]
            finite = np.isfinite(a)
            if finite.any():
                times, where = np.unique(t[finite], return_inverse=True)
                mins = np.full(times.size, np.inf)
                np.minimum.at(mins, where, a[finite])
                self._accel_times.append(times)
                self._accel_mins.append(mins)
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

    def peak_decel_mps2(self, since: float) -> float | None:
        """The largest deceleration (>= 0) of any vehicle at t >= since, as severity.peak_decel_from_fcd
        reads it; None when the scan did not read the accelerations (or the file has none)."""
        if self._accel_times is None or not self._accel_read:
            return None
        if not self._accel_times:
            return 0.0
        t, m = np.concatenate(self._accel_times), np.concatenate(self._accel_mins)
        keep = t >= since
        peak = float(-m[keep].min()) if keep.any() else 0.0
        return peak if peak > 0.0 else 0.0  # never -0.0 (a fleet that never braked: its minimum is 0.0)

    def metrics(self, vehicles: Iterable[str] | None = None, first_collision_s: float | None = None) -> list:
        """PhaseMetrics as PhaseAccumulator(phases, vehicles).result(first_collision_s) gives them."""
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
                valid=bool(vs.any()) and (first_collision_s is None or phase.end_s <= first_collision_s),
            ))
        return out

    def energy_records(self, electric_types: Iterable[str]) -> list:
        """devices.VehicleEnergy per phase and vehicle, in energy_per_vehicle's order."""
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
         chunk_rows: int = CHUNK_ROWS, acceleration: bool = False) -> FcdScan:
    """One pass over an FCD CSV; with step_length_s also the energy sums (needs `type`, reads `fuel`, `electricity`);
    with acceleration also the lowest acceleration per timestep (reads `acceleration`: FcdScan.peak_decel_mps2).

    Rows are reduced in chunks of exactly chunk_rows rows (not per record batch, whose size in rows
    depends on the columns' width), so the rounding of the sums depends on the rows only: two FCD
    files of one run with different columns give identical numbers."""
    result = FcdScan(phases, step_length_s, acceleration)
    columns = [TIME, ID, SPEED, LEADER, GAP] + ([TYPE] if step_length_s is not None else [])
    optional = ((FUEL, ELECTRICITY) if step_length_s is not None else ()) + ((ACCELERATION,) if acceleration else ())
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
