"""The one reader of a run folder (what `sumo-attacks run` and every campaign write, docs/outputs.md).

`RunFolder(path)` reads each file the first time it is asked for and keeps it: run.json, the
metrics.csv rows, collisions.csv, detection_summary.csv, mitigation.csv, energy.csv and, for the
figures, the per-vehicle time series of fcd.xml (streamed). The paper report, the beyond report,
a sweep's results table and the figures all read run folders through it.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import bisect
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run.fcd_metrics import find_fcd

log = logging.getLogger(__name__)


def read_csv_rows(path: Path) -> list[dict]:
    """The rows of a CSV file as dicts ([] when the file does not exist)."""
    path = Path(path)
    if not path.is_file():
        return []
    with path.open(encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def number(text: str | None) -> float:
    """A CSV cell as a float; NaN for an empty or unreadable cell."""
    try:
        return float(text) if text not in (None, "") else math.nan
    except ValueError:
        return math.nan


@dataclass
class Series:
    """One run's per-vehicle time series (for the figures)."""

    times: dict[str, list[float]]
    gaps: dict[str, list[float]]
    speeds: dict[str, list[float]]
    attacked: tuple[str, ...]
    types: dict[str, str]  # vehicle id -> vType id
    under_attack: bool  # False for the baseline: `attacked` are then the scenario's target positions
    window_s: tuple[float, float] | None
    first_collision_s: float | None
    first_collider: str | None
    contacts: dict[str, float] = field(default_factory=dict)  # vehicle -> time of its first contact (collider or victim)
    phases: dict[str, tuple[float, float]] = field(default_factory=dict)  # phase name -> (start_s, end_s)
    positions: dict[str, list[float]] = field(default_factory=dict)  # FCD pos on the lane (m)
    lanes: dict[str, list[str]] = field(default_factory=dict)  # FCD lane id per sample

    def until_contact(self, vid: str) -> int:
        """How many of vid's samples lie at or before its first contact (all of them without one)."""
        times = self.times.get(vid, [])
        t = self.contacts.get(vid)
        if t is None:
            return len(times)
        return bisect.bisect_right(times, t + 1e-9)


class RunFolder:
    """A run folder, read lazily; every property reads its file once."""

    def __init__(self, path: Path):
        self.path = Path(path)

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def finished(self) -> bool:
        """run.json is written last: a folder without it holds no finished run."""
        return (self.path / "run.json").is_file()

    @cached_property
    def summary(self) -> dict | None:
        """run.json, or None when it is missing or unreadable."""
        try:
            data = json.loads((self.path / "run.json").read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):  # RecursionError: nested too deep
            return None
        return data if isinstance(data, dict) else None

    @cached_property
    def metrics(self) -> list[dict]:
        """metrics.csv: one row per phase (and group, for sumocfg runs), cells as text."""
        return read_csv_rows(self.path / "metrics.csv")

    @cached_property
    def metrics_by_phase(self) -> dict[str, dict]:
        return {r["phase"]: r for r in self.metrics}

    @cached_property
    def collisions(self) -> list[dict]:
        """collisions.csv: one row per collision event, in time order."""
        return read_csv_rows(self.path / "collisions.csv")

    @cached_property
    def detection(self) -> list[dict]:
        """detection_summary.csv: one row per detector."""
        return read_csv_rows(self.path / "detection_summary.csv")

    @cached_property
    def detection_vehicles(self) -> list[dict]:
        """detection.csv: one row per detector and watched vehicle."""
        return read_csv_rows(self.path / "detection.csv")

    @cached_property
    def mitigation(self) -> list[dict]:
        return read_csv_rows(self.path / "mitigation.csv")

    @cached_property
    def energy(self) -> list[dict]:
        return read_csv_rows(self.path / "energy.csv")

    @property
    def first_collision_s(self) -> float | None:
        """As run.json records it."""
        return (self.summary or {}).get("first_collision_s")

    @property
    def contacts(self) -> dict[str, float]:
        """vehicle -> time of its first contact, as collider or victim (collisions.csv)."""
        out: dict[str, float] = {}
        for row in self.collisions:
            t = number(row.get("time_s"))
            for vid in (row.get("collider"), row.get("victim")):
                if vid and not math.isnan(t) and (vid not in out or t < out[vid]):
                    out[vid] = t
        return out

    @property
    def first_pair(self) -> tuple[str, str] | None:
        """(collider, victim) of the first collision."""
        rows = self.collisions
        return (rows[0]["collider"], rows[0]["victim"]) if rows else None

    def series(self) -> Series:
        """The per-vehicle time series of the run's FCD (fcd.csv[.gz] or fcd.xml[.gz], streamed), with run.json's attack and window."""
        from sumo_attacks.reports.fcd_columns import read_fcd_columns, series_lists  # lazy: loads numpy

        fcd = find_fcd(self.path)
        if fcd is None:
            raise ConfigError(str(self.path), "fcd", "the run folder keeps no FCD (run with --fcd keep or gzip)")
        summary = self.summary or {}
        times, gaps, speeds, types, positions, lanes = series_lists(read_fcd_columns(fcd))  # columnar, read once per file
        pair = self.first_pair
        attack = summary.get("attack", {}).get("name", "none")
        window = tuple(summary["window_s"]) if attack != "none" and summary.get("window_s") else None
        attacked = tuple(summary.get("attacked", ()))
        phases = {}
        for name, bounds in ((summary.get("config") or {}).get("phases") or {}).items():
            if isinstance(bounds, (list, tuple)) and len(bounds) == 2:
                phases[name] = (float(bounds[0]), float(bounds[1]))
        return Series(times, gaps, speeds, attacked, types, attack != "none", window, summary.get("first_collision_s"),
                      pair[0] if pair else None, self.contacts, phases, positions, lanes)


def run_folders(folder: Path) -> list[RunFolder]:
    """The finished run folders directly under folder, by name. A folder whose run.json is not a
    finished run's record (unreadable, not an object, a failed run) is left out, with a warning."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    out = []
    for p in sorted(folder.iterdir()):
        if not (p / "run.json").is_file():
            continue
        run = RunFolder(p)
        if run.summary is None or run.summary.get("status", "ok") != "ok":
            log.warning("%s: not a finished run's record: left out of the report", p / "run.json")
            continue
        out.append(run)
    return out
