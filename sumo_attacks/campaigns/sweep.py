"""Running a sweep: every run not yet finished in DIR, on an executor, resumable, one folder lock.

The sweep file itself (parsing, validation, expansion) is sumo_attacks/campaigns/sweep_file.py;
the outputs (run folders, results.parquet) sumo_attacks/campaigns/results.py.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from sumo_attacks.campaigns.progress import show_progress
from sumo_attacks.campaigns import results
from sumo_attacks.campaigns.executors import DEFAULT_RUN_TIMEOUT_S, make_executor
from sumo_attacks.campaigns.sweep_file import RunSpec, Sweep, load_sweep, parse_sweep  # noqa: F401 - the sweep API in one place
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.interrupts import sigterm_as_interrupt
from sumo_attacks.sumo.versions import check_sumo_versions
from sumo_attacks.run.outputs import write_text_atomic

RESULTS_REFRESH_S = 30.0  # results.parquet is rewritten this often while a sweep runs


@dataclass(frozen=True)
class SweepOutcome:
    out_dir: Path
    total: int
    ok: int
    failed: int
    skipped: int
    results_path: Path
    wall_time_s: float
    errors: tuple[str, ...] = ()  # the failed runs' errors ("ConfigError: ..."), of this invocation

    def refused_input(self) -> str | None:
        """The bad-input message when every run of this invocation failed on bad input (a ConfigError: SUMO
        refused the configuration's net or options at start, the targets matched no vehicle, ...), which
        `run` reports with exit 2 and a sweep's own checks cannot see before SUMO starts; else None."""
        prefix = ConfigError.__name__ + ": "
        if self.ok or not self.failed or len(self.errors) != self.failed or not all(e.startswith(prefix) for e in self.errors):
            return None
        distinct = list(dict.fromkeys(e[len(prefix):] for e in self.errors))
        more = f" (and {len(distinct) - 1} other message(s))" if len(distinct) > 1 else ""
        return f"{distinct[0]}{more}: every run of the sweep failed on it"


class _DirLock:
    """An exclusive lock on DIR/.sweep.lock: two sweeps must not write one folder at once."""

    def __init__(self, out_dir: Path):
        self.path = Path(out_dir) / ".sweep.lock"
        self._fh = None

    def __enter__(self) -> "_DirLock":
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            return self
        self._fh = self.path.open("a")
        try:
            fcntl.flock(self._fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._fh.close()
            self._fh = None
            raise ConfigError("--out", str(self.path.parent), "another sweep is writing into this folder") from None
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fh is not None:
            self._fh.close()


def run_sweep(
    sweep: Sweep,
    out_dir: Path,
    *,
    workers: int = 1,
    resume: bool = False,
    executor: str = "local",
    scheduler: str | None = None,
    progress: bool = True,
    runs: list[RunSpec] | None = None,
    run_timeout_s: float | None = DEFAULT_RUN_TIMEOUT_S,
) -> SweepOutcome:
    """Run every run of a sweep not yet finished in out_dir; write DIR/runs/* and DIR/results.parquet.

    A run that fails, crashes its worker or takes longer than `run_timeout_s` (None: no limit)
    is recorded as a failed run and the others go on."""
    started = time.perf_counter()
    runs = sweep.runs() if runs is None else runs
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("--out", str(out_dir), "exists and is not a folder")
    engine = make_executor(executor, workers, results.execute_run, results.failed_row, scheduler, run_timeout_s)  # checks the options before any write
    check_sumo_versions()  # once, before any write: the four SUMO packages must be one release
    out_dir.mkdir(parents=True, exist_ok=True)
    with _DirLock(out_dir):
        root = results.runs_dir(out_dir)
        existing = [p for p in root.iterdir() if not p.name.startswith(".")] if root.is_dir() else []
        if existing and not resume:
            raise ConfigError("--out", str(out_dir), f"already holds {len(existing)} run folder(s): pass --resume to continue that sweep, or choose another folder")
        results.clean_partials(out_dir)
        if Path(sweep.source).is_file():
            write_text_atomic(out_dir / "sweep.toml", Path(sweep.source).read_text(encoding="utf-8"))
        finished = {r.run_id for r in runs if results.is_finished(results.run_dir(out_dir, r.run_id))}
        tasks = [
            results.RunTask(r.run_id, r.settings, r.swept, str(out_dir.resolve()), sweep.fcd, sweep.source)
            for r in runs
            if r.run_id not in finished
        ]
        meta = {"sweep": sweep.name, "source": sweep.source, "swept": list(sweep.swept), "runs": len(runs)}
        rows = {rid: results.row_from_run_dir(results.run_dir(out_dir, rid)) for rid in finished}
        counts = {"ok": 0, "failed": 0}
        errors: list[str] = []
        warned: set[str] = set()
        bar = _progress(len(runs), len(finished), progress)
        last_write = time.monotonic()
        with sigterm_as_interrupt():  # `kill PID` stops a sweep as Ctrl-C does
            try:
                if tasks:
                    with engine:
                        for row in engine.map_unordered(tasks):
                            for message in row.pop(results.WARNINGS_KEY, ()):
                                if message not in warned:  # once per sweep, not once per run
                                    warned.add(message)
                                    bar.write(f"WARNING: {message}", file=sys.stderr)
                            rows[row["run_id"]] = row
                            counts["ok" if row["status"] == results.STATUS_OK else "failed"] += 1
                            if row["status"] != results.STATUS_OK:
                                errors.append(str(row.get("error") or ""))
                            bar.set_postfix(ok=counts["ok"], failed=counts["failed"], skipped=len(finished), refresh=False)
                            bar.update(1)
                            if time.monotonic() - last_write > RESULTS_REFRESH_S:
                                results.write_results(list(rows.values()), out_dir, meta)
                                last_write = time.monotonic()
            finally:
                bar.close()
                # from the folders on disk: what is published is what counts, even after an interrupt
                path = results.write_results(results.collect_rows(out_dir, [r.run_id for r in runs]), out_dir, meta)
    if progress:
        sys.stderr.flush()
    return SweepOutcome(out_dir, len(runs), counts["ok"], counts["failed"], len(finished), path, time.perf_counter() - started,
                        tuple(errors))


def _progress(total: int, initial: int, enabled: bool):
    bar = tqdm(total=total, initial=initial, file=sys.stderr, unit="run", dynamic_ncols=True, mininterval=0.5, disable=not show_progress(enabled), desc="sweep")
    bar.set_postfix(ok=0, failed=0, skipped=initial, refresh=False)
    return bar
