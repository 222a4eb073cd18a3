"""Writing a run's output files atomically (temporary file in the same folder, then rename).

A run killed mid-way leaves no file that looks complete; run.json is written last and marks a
finished run.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterable, Sequence

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.sumo.fcd import Collision
from sumo_attacks.run.metrics import PhaseMetrics

METRICS_COLUMNS = ("phase", "start_s", "end_s", "v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s", "valid")
COLLISION_COLUMNS = ("time_s", "collider", "victim", "kind")


def write_text_atomic(path: Path, text: str) -> Path:
    """`text` (UTF-8, newlines as given) into `path`, in one rename: a reader never sees it half-written."""
    return _write_atomic(path, text.encode("utf-8"))


def write_gzip_atomic(path: Path, text: str) -> Path:
    """write_text_atomic's gzip twin: `text` compressed (level 6, no name or time in the header, so the
    same text gives the same bytes), into place in one rename."""
    import gzip

    return _write_atomic(path, gzip.compress(text.encode("utf-8"), compresslevel=6, mtime=0))


def _write_atomic(path: Path, data: bytes) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual permissions, like SUMO's
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0o022)  # reading the umask means setting it: put it straight back
    os.umask(mask)
    return mask


def move_atomic(src: Path, dst: Path) -> Path:
    """Move a finished file into place (same filesystem: a rename)."""
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.replace(src, dst)
    except OSError:
        tmp = dst.with_name(f".{dst.name}.part")
        shutil.copyfile(src, tmp)
        os.replace(tmp, dst)
        Path(src).unlink(missing_ok=True)
    return dst


def fmt(value: object) -> str:
    """Numbers as the CSV files carry them: fixed 6 decimals, empty for NaN."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6f}"
    return str(value)


def csv_text(columns: Sequence[str], rows: Iterable[dict]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([fmt(row[c]) for c in columns])
    return buf.getvalue()


def metrics_csv(metrics: Sequence[PhaseMetrics]) -> str:
    return csv_text(METRICS_COLUMNS, (m.row() for m in metrics))


def collisions_csv(collisions: Sequence[Collision]) -> str:
    rows = ({"time_s": c.time_s, "collider": c.collider, "victim": c.victim, "kind": c.kind} for c in collisions)
    return csv_text(COLLISION_COLUMNS, rows)


def json_text(data: dict) -> str:
    return json.dumps(data, indent=2, sort_keys=True, default=_json_default) + "\n"


def _json_default(value: object):
    if isinstance(value, (set, frozenset, tuple)):
        return list(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def prepare_out_dir(out_dir: Path, option: str = "--out") -> Path:
    """Check and create an output folder before anything runs."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(option, str(out_dir), "exists and is not a folder")
    try:
        resolved = out_dir.resolve()
    except (RuntimeError, OSError):  # a symlink loop
        raise ConfigError(option, str(out_dir), "a symbolic link loop, not a folder") from None
    if ":" in str(resolved):
        # SUMO reads an output path of the form host:port as a socket to write to
        raise ConfigError(option, str(out_dir), "contains ':', which SUMO reads as host:port; choose a folder without ':'")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a parent that is a file, no permission, a read-only place
        raise ConfigError(option, str(out_dir), f"cannot create the folder ({exc.strerror or exc})") from None
    return out_dir
