"""SUMO's FCD written as CSV (`--fcd-output fcd.csv[.gz]`), or as Parquet: the streaming reader.

SUMO's CSV FCD: `;`-separated, a header line (`timestep_time;vehicle_id;vehicle_speed;...`),
rows in time order, `-1` as leaderGap and an empty leaderID where no leader is in range. Read
with pyarrow.csv in record batches of BLOCK_SIZE bytes (memory flat in run length); the metrics
over it are computed vectorised by sumo_attacks/run/fcd_scan.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np
import pyarrow as pa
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
ACCELERATION = "vehicle_acceleration"
_NUMBERS = (TIME, SPEED, POS, GAP, FUEL, ELECTRICITY)
_STRINGS = (ID, TYPE, LEADER, LANE)


@dataclass(frozen=True, slots=True)
class FcdSample:
    time_s: float
    vehicle_id: str
    vehicle_type: str
    speed_mps: float
    gap_m: float | None  # SUMO's leaderGap: bumper to bumper; None when no leader was in range
    pos_m: float | None
    lane: str


def _header(path: Path) -> list[str]:
    try:
        if str(path).endswith(".gz"):
            import gzip

            with gzip.open(path, "rt", encoding="utf-8") as f:
                return f.readline().rstrip("\r\n").split(";")
        with Path(path).open("r", encoding="utf-8") as f:
            return f.readline().rstrip("\r\n").split(";")
    except (OSError, EOFError, UnicodeDecodeError) as exc:  # not gzip, truncated, not text
        raise ConfigError(str(path), "", f"not a readable FCD CSV ({exc})") from None


def _ends_with_line_break(path: Path) -> bool:
    with path.open("rb") as f:
        f.seek(0, 2)
        if f.tell() == 0:
            return True  # an empty file: refused for its missing columns
        f.seek(-1, 2)
        return f.read(1) == b"\n"


def _without_vehicles(header: list[str]) -> bool:
    """SUMO's CSV FCD of a run in which no vehicle was ever written: the time column alone (its XML
    holds empty <timestep/> elements), read as a file without samples, as the XML is."""
    return header == [TIME]


def open_batches(path: Path, columns: Sequence[str], *, block_size: int = BLOCK_SIZE, optional: Sequence[str] = ()):
    """A pyarrow CSV stream reader of `columns` (ids as dictionaries) and those `optional` ones present;
    None for SUMO's CSV of a run without any vehicle (its time column alone)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "", "FCD file not found")
    header = _header(path)
    if _without_vehicles(header):
        return None
    if not path.name.endswith(".gz") and not _ends_with_line_break(path):
        # SUMO ends every row with a line break: a file cut while SUMO wrote it (a crash, a full
        # disk) would otherwise give its last row's cut number (a .gz cut anywhere is refused by gzip)
        raise ConfigError(str(path), "", "FCD CSV does not end with a line break: truncated")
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
            parse_options=pacsv.ParseOptions(delimiter=";", invalid_row_handler=_short_row),
            convert_options=pacsv.ConvertOptions(include_columns=wanted, column_types={c: types[c] for c in wanted if c in types},
                                                 strings_can_be_null=False, quoted_strings_can_be_null=False),
        )
    except (pa.ArrowInvalid, OSError) as exc:
        raise ConfigError(str(path), "", f"not a readable FCD CSV ({exc})") from None


def _short_row(row) -> str:
    """pyarrow's handler of a row whose column count is not the header's: SUMO before 1.28 writes a
    person's or container's row with its own, fewer attributes (measured in 1.26); persons are not
    vehicles (vehicle_rows leaves them out), so such a row is skipped. Any other is an error."""
    return "skip" if row.actual_columns < row.expected_columns else "error"


def _batches(path: Path, columns: Sequence[str], block_size: int, optional: Sequence[str] = ()) -> Iterator[pa.RecordBatch]:
    """Record batches in time order (checked: the metrics assume nothing about order, energy does),
    of a CSV FCD or of SUMO's Parquet FCD (sumo/fcd_parquet.py: the same columns)."""
    last = -math.inf
    for batch in _raw_batches(path, columns, block_size, optional):
        if batch.num_rows == 0:
            continue
        t = _floats(batch, TIME)
        if t[0] < last or np.any(t[1:] < t[:-1]):
            raise ConfigError(str(path), TIME, "timesteps are not in time order")
        last = t[-1]
        yield batch


def _raw_batches(path: Path, columns: Sequence[str], block_size: int, optional: Sequence[str]) -> Iterator[pa.RecordBatch]:
    from sumo_attacks.sumo.fcd_parquet import is_parquet, parquet_batches

    if is_parquet(path):
        yield from parquet_batches(path, columns, optional, _STRINGS)
        return
    reader = open_batches(path, columns, block_size=block_size, optional=optional)
    if reader is None:
        return  # no vehicle in the whole file
    while True:
        try:
            yield reader.read_next_batch()
        except StopIteration:
            return
        except (pa.ArrowInvalid, OSError) as exc:  # OSError: a truncated or corrupt .gz
            raise ConfigError(str(path), "", f"malformed FCD CSV ({exc})") from None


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


def _gap(batch: pa.RecordBatch) -> tuple[np.ndarray, np.ndarray]:
    """(gap, has_gap): SUMO's -1 without a leader id is no gap (as sumo_attacks.sumo.fcd._gap_m)."""
    gap = _floats(batch, GAP)
    leader = batch.column(LEADER)
    empty = np.array([name == "" for name in leader.dictionary.to_pylist()], dtype=bool)
    no_leader = empty[_indices(leader)] if empty.size else np.ones(gap.size, dtype=bool)
    return gap, np.isfinite(gap) & ~((gap < 0) & no_leader)


def vehicle_rows(batch: pa.RecordBatch) -> np.ndarray:
    """Which rows are vehicle samples. SUMO's CSV (and Parquet) FCD writes a timestep without any
    vehicle as one row with an empty id, and its persons and containers as rows of the same
    `vehicle_*` columns (in XML they are <person> and <container> elements): those carry no leader
    attributes, where every vehicle's row has a leaderGap (-1 without a leader) once the leader
    attributes are written at all."""
    ids = batch.column(ID)
    named = np.array([name != "" for name in ids.dictionary.to_pylist()], dtype=bool)
    keep = named[_indices(ids)] if named.size else np.zeros(batch.num_rows, dtype=bool)
    if GAP in batch.schema.names:
        keep &= ~np.isnan(_floats(batch, GAP))
    return keep


def iter_samples(path: Path, *, block_size: int = BLOCK_SIZE):
    """Every row of an FCD CSV as sumo_attacks.sumo.fcd.FcdSample, in file order (for figures and tools)."""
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
        vehicle = vehicle_rows(batch).tolist()
        for k in range(n):
            if not vehicle[k]:
                continue  # a timestep without any vehicle, or a person or container (vehicle_rows)
            p = pos[k]
            yield FcdSample(t[k], ids[k], types[k], speed[k], gaps[k], None if p is None or p != p else p, lanes[k])
