"""A run's FCD as per-vehicle columns, read once for its figures (the 2x2 figure and the space-time diagram).

The figures used to build one Python object per FCD row, twice per run (the time series, then
the space-time points): 145,000 rows of a 120 s ring run took about 0.4 s each time. Here a CSV
or Parquet FCD (the figure runs of `reproduce` keep SUMO's Parquet) is read with pyarrow into numpy columns, split by vehicle with one stable sort, and kept
for the next reader of the same file in this process (a figure worker reads each run twice). An
XML FCD is read through the streaming sample reader, as before. The values are the very floats
`sumo_attacks.run.fcd_metrics.iter_samples` gives (tests/test_fcd_columns.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np

from sumo_attacks.run.fcd_metrics import iter_samples


@dataclass(frozen=True)
class FcdColumns:
    """Per vehicle (in the order vehicles first appear in the file), its samples in file order."""

    vehicles: tuple[str, ...]
    types: dict[str, str]  # vType of the vehicle's first sample
    rows: dict[str, np.ndarray]  # the samples' row numbers in the file (int)
    time_s: dict[str, np.ndarray]
    speed_mps: dict[str, np.ndarray]
    gap_m: dict[str, np.ndarray]  # NaN: no leader in range
    pos_m: dict[str, np.ndarray]  # NaN: not written
    lanes: dict[str, list[str]]


def read_fcd_columns(path: Path) -> FcdColumns:
    """The FCD file's columns (cached per file and its size and modification time)."""
    path = Path(path)
    stat = path.stat()
    return _read(str(path.resolve()), stat.st_size, stat.st_mtime_ns)


@lru_cache(maxsize=4)
def _read(path: str, size: int, mtime_ns: int) -> FcdColumns:
    from sumo_attacks.sumo.fcd import is_tabular

    if is_tabular(Path(path)):
        return _from_table(Path(path))
    return _from_samples(Path(path))


def _from_table(path: Path) -> FcdColumns:
    """A CSV or Parquet FCD (sumo/fcd_csv.py: the same record batches) as per-vehicle columns."""
    # lazy: loads pyarrow
    from sumo_attacks.sumo.fcd_csv import GAP, ID, LANE, LEADER, POS, SPEED, TIME, TYPE, _batches, _floats, _gap, _indices, vehicle_rows
    from sumo_attacks.sumo.fcd_csv import BLOCK_SIZE

    names: dict[str, dict[str, int]] = {"id": {}, "type": {}, "lane": {}}
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "speed", "gap", "pos", "id", "type", "lane", "vehicle")}

    def codes(kind: str, column) -> np.ndarray:
        table = names[kind]
        lut = np.array([table.setdefault(s, len(table)) for s in column.dictionary.to_pylist()], dtype=np.int64)
        return lut[_indices(column)] if lut.size else np.zeros(len(column), dtype=np.int64)

    for batch in _batches(path, [TIME, ID, SPEED], BLOCK_SIZE, optional=(TYPE, LEADER, GAP, POS, LANE)):
        have = batch.schema.names
        n = batch.num_rows
        parts["t"].append(_floats(batch, TIME))
        parts["vehicle"].append(vehicle_rows(batch))
        parts["speed"].append(_floats(batch, SPEED))
        if GAP in have and LEADER in have:
            gap, has = _gap(batch)
            parts["gap"].append(np.where(has, gap, np.nan))
        else:
            parts["gap"].append(np.full(n, np.nan))
        parts["pos"].append(_floats(batch, POS) if POS in have else np.full(n, np.nan))
        parts["id"].append(codes("id", batch.column(ID)))
        for kind, col in (("type", TYPE), ("lane", LANE)):
            parts[kind].append(codes(kind, batch.column(col)) if col in have else np.full(n, names[kind].setdefault("", len(names[kind]))))
    if not parts["t"]:
        return FcdColumns((), {}, {}, {}, {}, {}, {}, {})
    t, speed, gap, pos, ids, types, lanes = (np.concatenate(parts[k]) for k in ("t", "speed", "gap", "pos", "id", "type", "lane"))
    id_names = _names(names["id"])
    keep = np.concatenate(parts["vehicle"])  # not a timestep without vehicles (one empty row), a person or container
    row = np.flatnonzero(keep)
    order = row[np.argsort(ids[row], kind="stable")]
    bounds = np.flatnonzero(np.diff(ids[order])) + 1
    groups = np.split(order, bounds) if order.size else []
    groups.sort(key=lambda g: g[0])  # vehicles in order of first appearance
    type_names, lane_names = _names(names["type"]), _names(names["lane"])
    out = _empty()
    for g in groups:
        vid = id_names[ids[g[0]]]
        out["vehicles"].append(vid)
        out["types"][vid] = type_names[types[g[0]]]
        out["rows"][vid] = g
        out["time_s"][vid], out["speed_mps"][vid], out["gap_m"][vid], out["pos_m"][vid] = t[g], speed[g], gap[g], pos[g]
        out["lanes"][vid] = [lane_names[c] for c in lanes[g].tolist()]
    return FcdColumns(tuple(out.pop("vehicles")), **out)


def _names(table: dict[str, int]) -> list[str]:
    out = [""] * len(table)
    for name, code in table.items():
        out[code] = name
    return out


def _empty() -> dict:
    return {"vehicles": [], "types": {}, "rows": {}, "time_s": {}, "speed_mps": {}, "gap_m": {}, "pos_m": {}, "lanes": {}}


def _from_samples(path: Path) -> FcdColumns:
    lists: dict[str, dict[str, list]] = {k: {} for k in ("rows", "time_s", "speed_mps", "gap_m", "pos_m", "lanes")}
    types: dict[str, str] = {}
    for k, s in enumerate(iter_samples(path)):
        v = s.vehicle_id
        if v not in types:
            types[v] = s.vehicle_type
            for d in lists.values():
                d[v] = []
        lists["rows"][v].append(k)
        lists["time_s"][v].append(s.time_s)
        lists["speed_mps"][v].append(s.speed_mps)
        lists["gap_m"][v].append(math.nan if s.gap_m is None else s.gap_m)
        lists["pos_m"][v].append(math.nan if s.pos_m is None else s.pos_m)
        lists["lanes"][v].append(s.lane)
    arrays = {k: {v: np.array(x, dtype=np.int64 if k == "rows" else float) for v, x in d.items()}
              for k, d in lists.items() if k != "lanes"}
    return FcdColumns(tuple(types), types, lanes=lists["lanes"], **arrays)


def path_points(cols: FcdColumns, offsets: dict[str, float], contacts: dict[str, float], every: int,
                edge_of: Callable[[str], str]):
    """sumo_attacks.reports.spacetime.path_positions over columns (`edge_of`: a lane's edge): per
    vehicle (in the order of its first drawn sample in the file) the kept (times, positions,
    speeds), and the contacts (t, x)."""
    drawn = []
    contact_at: dict[str, tuple[float, float]] = {}
    edge_offset = {}
    for vid in cols.vehicles:
        t, pos = cols.time_s[vid], cols.pos_m[vid]
        lanes = cols.lanes[vid]
        for lane in set(lanes).difference(edge_offset):  # each lane's offset looked up once, not per sample
            edge_offset[lane] = offsets.get(edge_of(lane), math.nan)
        off = np.fromiter(map(edge_offset.__getitem__, lanes), dtype=float, count=len(lanes))
        tc = contacts.get(vid)
        ok = ~np.isnan(off) & ~np.isnan(pos)
        if tc is not None:
            ok &= ~(t > tc + 1e-9)
        idx = np.flatnonzero(ok)
        if not idx.size:
            continue
        x = off[idx] + pos[idx]
        at_contact = np.abs(t[idx] - tc) <= 1e-9 if tc is not None else np.zeros(idx.size, dtype=bool)
        if at_contact.any():
            last = np.flatnonzero(at_contact)[-1]
            contact_at[vid] = (float(t[idx][last]), float(x[last]))
        chosen = (np.arange(idx.size) % every == 0) | at_contact
        if not chosen.any():
            continue
        sel = idx[chosen]
        drawn.append((int(cols.rows[vid][sel[0]]), vid, t[sel].tolist(), x[chosen].tolist(), cols.speed_mps[vid][sel].tolist()))
    drawn.sort(key=lambda d: d[0])
    return [d[1:] for d in drawn], contact_at


def series_lists(cols: FcdColumns) -> tuple[dict, dict, dict, dict, dict, dict]:
    """(times, gaps, speeds, types, positions, lanes) as the lists of `RunFolder.series`."""
    times = {v: cols.time_s[v].tolist() for v in cols.vehicles}
    gaps = {v: cols.gap_m[v].tolist() for v in cols.vehicles}
    speeds = {v: cols.speed_mps[v].tolist() for v in cols.vehicles}
    positions = {v: cols.pos_m[v].tolist() for v in cols.vehicles}
    lanes = {v: list(cols.lanes[v]) for v in cols.vehicles}
    return times, gaps, speeds, dict(cols.types), positions, lanes


__all__ = ["FcdColumns", "read_fcd_columns", "path_points", "series_lists"]
