"""A sweep's outputs: one folder per run, published atomically, and DIR/results.parquet.

A run is written into a hidden sibling `runs/.<run_id>.part-*` and renamed to `runs/<run_id>`
only when it is complete, so a killed sweep loses no finished run and leaves nothing that looks
finished. A run folder holds the `run` command's files; its run.json also carries `status`
(ok or failed) and a `sweep` block (run id, settings, the vehicles drawn). `results.parquet` is
rebuilt from the run folders, one row per run, and replaced atomically.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import traceback
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from sumo_attacks.campaigns.penetration import resolve_settings
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.reports.run_folder import RunFolder, number
from sumo_attacks.run.config import SUMOCFG_KEY
from sumo_attacks.run.outputs import json_text
from sumo_attacks.run.runner import run_settings

RESULTS_FILE = "results.parquet"
RUNS_DIR = "runs"
STATUS_OK = "ok"
STATUS_FAILED = "failed"
PHASE_METRICS = ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s", "valid")
#: SUMO's device columns (sumo_attacks.run.devices.DEVICE_COLUMNS; runs with `devices = true`), per phase
DEVICE_METRICS = ("min_ttc_s", "max_drac_mps2", "min_ttc_fleet_s", "acc_kwh_per_100km", "acc_l_per_100km", "hdv_l_per_100km")
#: per-detector columns from detection_summary.csv (runs with `detection` or `mitigation`)
DETECTION_METRICS = ("tpr", "fpr", "detection_s", "latency_s", "lead_s")
ERROR_CHARS = 500  # the error column keeps the first line, cut here; error.txt has the traceback
PARQUET_METADATA_KEY = b"sumo_attacks"
_PARTIAL_MARKERS = (".part-", ".stale-")
_TEXT_COLUMNS = ("run_id", "status", "error", "acc_vehicles", "attacked")


@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs to do one run (plain, picklable data)."""

    run_id: str
    settings: dict[str, Any]
    swept: tuple[str, ...]
    out_dir: str
    fcd: str = "keep"
    source: str = "sweep"
    extra: dict[str, Any] = field(default_factory=dict)


def runs_dir(out_dir: Path) -> Path:
    return Path(out_dir) / RUNS_DIR


def run_dir(out_dir: Path, run_id: str) -> Path:
    return runs_dir(out_dir) / run_id


def read_run_json(folder: Path) -> dict | None:
    return RunFolder(folder).summary


def is_finished(folder: Path) -> bool:
    """A run folder whose run.json says status ok (the only runs --resume skips)."""
    data = read_run_json(folder)
    return bool(data) and data.get("status") == STATUS_OK


def clean_partials(out_dir: Path) -> int:
    """Remove temporary run folders a killed sweep left behind; returns how many."""
    folder = runs_dir(out_dir)
    if not folder.is_dir():
        return 0
    n = 0
    for path in folder.iterdir():
        if path.name.startswith(".") and any(m in path.name for m in _PARTIAL_MARKERS):
            shutil.rmtree(path, ignore_errors=True)
            n += 1
    return n


# --------------------------------------------------------------------------- one run (in a worker)


def _peak_rss_mb() -> float:
    try:
        import resource
    except ImportError:  # pragma: no cover - not on POSIX
        return math.nan
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def _sweep_block(task: RunTask, resolved: Mapping[str, Any] | None) -> dict:
    return {
        "run_id": task.run_id,
        "source": task.source,
        "settings": dict(task.settings),
        "swept": list(task.swept),
        "resolved": dict(resolved) if resolved is not None else None,
        "worker_pid": os.getpid(),
        "worker_peak_rss_mb": round(_peak_rss_mb(), 1),
        "worker_cpu_s": round(sum(os.times()[:2]), 3),  # the worker process's CPU time so far
        **task.extra,
    }


def publish(tmp: Path, final: Path) -> None:
    """Rename a complete temporary run folder to its final name (replacing an unfinished one)."""
    while True:
        if final.exists():
            stale = final.with_name(f".{final.name}.stale-{uuid.uuid4().hex[:8]}")
            os.rename(final, stale)
            try:
                os.rename(tmp, final)
            finally:
                shutil.rmtree(stale, ignore_errors=True)
            return
        try:
            os.rename(tmp, final)
            return
        except OSError:
            if not final.exists():
                raise  # something else went wrong; otherwise someone created it meanwhile: retry


def write_failed_run(task: RunTask, error: str, details: str = "", resolved: Mapping[str, Any] | None = None) -> Path:
    """Record a failed run: runs/<run_id>/ with run.json (status failed, the error) and error.txt."""
    root = runs_dir(Path(task.out_dir))
    tmp = root / f".{task.run_id}.part-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True, exist_ok=True)
    return _finish_failed(task, tmp, error, details, resolved)


#: a fresh run's row carries its input warnings under this key to the sweep, which logs each text once
WARNINGS_KEY = "_warnings"


def failed_row(task: RunTask, error: str) -> dict:
    """The results row of a run its worker could not report on (the process died or timed out):
    the failed run is recorded in its folder first (the executors' `fail_fn` of a sweep). The
    temporary folder the worker left behind becomes the failed run's folder: SUMO's log in it
    usually says why."""
    root = runs_dir(Path(task.out_dir))
    leftovers = sorted(root.glob(f".{task.run_id}.part-*")) if root.is_dir() else []
    if not leftovers:
        return row_from_run_dir(write_failed_run(task, error))
    for other in leftovers[1:]:
        shutil.rmtree(other, ignore_errors=True)
    return row_from_run_dir(_finish_failed(task, leftovers[0], error, "", None))


def _finish_failed(task: RunTask, tmp: Path, error: str, details: str, resolved) -> Path:
    for path in list(tmp.iterdir()):
        if path.name != "sumo.log":  # keep SUMO's own log: it usually says why
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    (tmp / "error.txt").write_text(details or error, encoding="utf-8")
    data = {"status": STATUS_FAILED, "error": error, "sweep": _sweep_block(task, resolved)}
    (tmp / "run.json").write_text(json_text(data), encoding="utf-8")
    final = run_dir(Path(task.out_dir), task.run_id)
    publish(tmp, final)
    return final


def execute_run(task: RunTask) -> dict:
    """Run one sweep run in this process and publish its folder; returns its results row.

    Any exception (bad input only found now, SUMO failing) makes a failed run, not an error.
    """
    root = runs_dir(Path(task.out_dir))
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f".{task.run_id}.part-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    resolved = None
    try:
        resolved = resolve_settings(task.settings, task.source)
        # SUMO writes the FCD as [output] fcd says (.gz itself): no second compression pass here
        # a sumocfg run: its own copies of the configuration's outputs, SUMO's messages in its sumo.log
        own = {"sumo_outputs": "run"} if SUMOCFG_KEY in resolved else {}
        run_settings({"fcd": task.fcd, **own, **resolved}, tmp, task.source)
        summary = read_run_json(tmp)
        if summary is None:
            raise RuntimeError("the run wrote no run.json")
        summary["status"] = STATUS_OK
        summary["sweep"] = _sweep_block(task, resolved)
        (tmp / "run.json").write_text(json_text(summary), encoding="utf-8")
        final = run_dir(Path(task.out_dir), task.run_id)
        publish(tmp, final)
        warnings = summary.get("warnings") or []
    except Exception as exc:  # noqa: BLE001 - isolation: one run's failure must not stop the sweep
        error = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"[:ERROR_CHARS]
        final = _finish_failed(task, tmp, error, traceback.format_exc(), resolved)
        warnings = []
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    row = row_from_run_dir(final)
    if warnings:
        row[WARNINGS_KEY] = warnings  # the sweep logs each once (campaigns/sweep.py), not into the table
    return row


# --------------------------------------------------------------------------- rows and the table


def _cell(value: Any) -> Any:
    """A settings value as one Parquet cell: lists become "1,5" (windows "60:90" stay lists too)."""
    if isinstance(value, (list, tuple)):
        return ",".join(_cell_text(v) for v in value)
    return value


def _cell_text(value: Any) -> str:
    if isinstance(value, float) and value == int(value):
        return str(int(value))
    return str(value)


def row_from_run_dir(folder: Path) -> dict:
    """One results row from a published run folder (the same for a fresh or a resumed run)."""
    run = RunFolder(folder)
    data = run.summary or {}
    sweep = data.get("sweep") or {}
    row: dict[str, Any] = {
        "run_id": sweep.get("run_id", run.name),
        "status": data.get("status", STATUS_FAILED),
        "error": data.get("error") if data.get("status") != STATUS_OK else None,
    }
    for key, value in (sweep.get("settings") or {}).items():
        row[key] = _cell(value)
    resolved = sweep.get("resolved") or {}
    if row["status"] == STATUS_OK:
        acc = (data.get("config") or {}).get("fleet", {}).get("acc_vehicles")
        attacked = data.get("attacked")
        row["acc_vehicles"] = _cell(acc) if acc is not None else _cell(resolved.get("fleet.acc_vehicles"))
        row["attacked"] = _cell(attacked) if attacked is not None else None
        row["acc_vehicles_n"] = len(acc) if acc is not None else None
        row["attacked_n"] = len(attacked) if attacked is not None else None
        first = data.get("first_collision_s")
        row["first_collision_s"] = math.nan if first is None else float(first)
        row["collided"] = first is not None
        row["collisions"] = int(data.get("collisions", 0))
        row["wall_time_s"] = data.get("wall_time_s")
        # severity (ComFASE/SUFI classes, sumo_attacks/run/severity.py): recorded by every run
        sev = next((c for c in data.get("controllers") or () if isinstance(c, dict) and c.get("kind") == "severity"), None)
        row["severity"] = sev.get("severity") if sev else None
        row["peak_decel_mps2"] = number(sev.get("peak_decel_mps2")) if sev else math.nan
        for m in run.metrics:
            # sumocfg runs have a group column: "all" vehicles (plain names) and "targeted" ones
            group = m.get("group") or "all"
            prefix = f"{m['phase']}_" if group == "all" else f"{group}_{m['phase']}_"
            for metric in PHASE_METRICS + DEVICE_METRICS:
                if metric in m:
                    row[prefix + metric] = (m[metric] == "true") if metric == "valid" else number(m[metric])
        # detection (runs with `detection` or `mitigation`): per detector, e.g. consistency_latency_s
        for d in run.detection:
            for metric in DETECTION_METRICS:
                if metric in d:
                    row[f"{d['detector']}_{metric}"] = number(d[metric])
    else:
        row["first_collision_s"] = math.nan
        row["collided"] = None
    row["worker_peak_rss_mb"] = sweep.get("worker_peak_rss_mb")
    return row


def results_frame(rows: Sequence[Mapping[str, Any]]):
    """The results table: one row per run, run_id first, columns of mixed types made text."""
    import pandas as pd

    frame = pd.DataFrame(list(rows))
    if frame.empty:
        return pd.DataFrame({"run_id": pd.Series(dtype="string"), "status": pd.Series(dtype="string")})
    for col in frame.columns:
        values = [v for v in frame[col] if v is not None and not (isinstance(v, float) and math.isnan(v))]
        kinds = {bool if isinstance(v, bool) else (float if isinstance(v, (int, float)) else type(v)) for v in values}
        if not kinds:
            frame[col] = frame[col].astype("string" if col in _TEXT_COLUMNS else "float64")
        elif col == "collided" or col.endswith("_valid") or kinds == {bool}:
            frame[col] = frame[col].astype("boolean")
        elif kinds == {float}:
            if all(isinstance(v, int) for v in values) and len(values) == len(frame):
                frame[col] = frame[col].astype("int64")
            else:
                frame[col] = pd.to_numeric(frame[col], errors="coerce").astype("float64")
        else:
            frame[col] = frame[col].map(lambda v: None if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)).astype("string")
    return frame.sort_values("run_id", kind="stable").reset_index(drop=True)


def write_results(rows: Sequence[Mapping[str, Any]], out_dir: Path, meta: Mapping[str, Any] | None = None) -> Path:
    """DIR/results.parquet from rows, written to a temporary file and renamed into place."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(out_dir) / RESULTS_FILE
    table = pa.Table.from_pandas(results_frame(rows), preserve_index=False)
    if meta:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), PARQUET_METADATA_KEY: json.dumps(dict(meta)).encode()})
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.part")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def read_results(path: Path):
    """A results.parquet as a DataFrame, and the sweep metadata stored with it."""
    import pyarrow.parquet as pq

    path = Path(path)
    if path.is_dir():
        path = path / RESULTS_FILE
    if not path.is_file():
        raise ConfigError(str(path), "", "results file not found")
    try:
        table = pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for a bad file
        raise ConfigError(str(path), "", f"not a readable Parquet file ({exc})") from None
    raw = (table.schema.metadata or {}).get(PARQUET_METADATA_KEY)
    try:
        meta = json.loads(raw) if raw else {}
    except (ValueError, RecursionError) as exc:  # a table written by something else, or damaged
        raise ConfigError(str(path), "metadata", f"not valid JSON ({exc})") from None
    swept = meta.get("swept", []) if isinstance(meta, dict) else None
    if not isinstance(swept, list) or not all(isinstance(c, str) for c in swept):
        raise ConfigError(str(path), "metadata", f"expected an object with a list of column names "
                          f"as 'swept', got {str(meta)[:80]!r}")
    return table.to_pandas(), meta


def collect_rows(out_dir: Path, run_ids: Iterable[str]) -> list[dict]:
    """Rows of the published run folders among run_ids (missing ones are left out)."""
    rows = []
    for rid in run_ids:
        folder = run_dir(out_dir, rid)
        if (folder / "run.json").is_file():
            rows.append(row_from_run_dir(folder))
    return rows
