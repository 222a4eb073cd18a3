"""SUMO's FCD written as Parquet (`--fcd-output fcd.parquet`): record batches with the CSV reader's columns.

SUMO names the Parquet columns as the CSV ones (`timestep_time`, `vehicle_id`, `vehicle_speed`, ...)
and stores the values as doubles at full precision, where the CSV prints them rounded (precision
3 at the ring's 0.033 s steps). Writing it costs SUMO a fraction of the CSV's text formatting and
compression (measured in docs/outputs.md). The batches come with the strings dictionary-encoded,
as the CSV reader gives them, so every reader of sumo/fcd_csv.py takes either file
(`fcd_csv._batches` dispatches on the name).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator, Sequence

import pyarrow as pa
import pyarrow.parquet as pq

from sumo_attacks.core.errors import ConfigError

#: rows per record batch (memory flat in run length, like the CSV reader's blocks)
BATCH_ROWS = 1 << 16


def is_parquet(path: Path) -> bool:
    return Path(path).name.endswith(".parquet")


def parquet_batches(path: Path, columns: Sequence[str], optional: Sequence[str], strings: Sequence[str]) -> Iterator[pa.RecordBatch]:
    """The record batches of `columns` and those `optional` ones present, `strings` as dictionaries."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "", "FCD file not found")
    try:
        names = pq.read_schema(str(path)).names
    except (OSError, pa.ArrowException) as exc:
        raise ConfigError(str(path), "", f"not a readable Parquet FCD ({exc})") from None
    missing = [c for c in columns if c not in names]
    if missing:
        raise ConfigError(str(path), missing[0], f"FCD Parquet lacks this column (has {', '.join(names)})")
    wanted = list(columns) + [c for c in optional if c in names and c not in columns]
    try:
        reader = pq.ParquetFile(str(path), read_dictionary=[c for c in wanted if c in strings])
        yield from reader.iter_batches(batch_size=BATCH_ROWS, columns=wanted, use_threads=False)
    except (OSError, pa.ArrowException) as exc:
        raise ConfigError(str(path), "", f"malformed FCD Parquet ({exc})") from None
