"""A run's FCD file: its name (format and compression) and the metrics read from it, CSV or XML.

CSV (the default) is read vectorised (sumo_attacks/run/fcd_scan.py), as is the Parquet FCD of
reproduce's figure runs; XML is streamed (sumo_attacks/run/metrics.py). Both give the same numbers to rounding. With `fcd = "gzip"` SUMO
itself writes the compressed file (`fcd.csv.gz`); nothing compresses it a second time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator, Sequence

from sumo_attacks.run.metrics import PhaseAccumulator, metrics_from_fcd


#: the FCD of reproduce's figure runs (RunConfig.fcd_attributes "figures", run/sources.py: fcd_name):
#: SUMO's Parquet FCD
FIGURE_FCD_FILE = "fcd.parquet"
#: the FCD file names a run folder may hold, in the order readers look for them
FCD_FILES = ("fcd.csv", "fcd.csv.gz", FIGURE_FCD_FILE, "fcd.xml", "fcd.xml.gz")


def fcd_file_name(fcd_format: str, mode: str) -> str:
    """fcd.csv / fcd.xml, with .gz when the run keeps its FCD compressed."""
    return f"fcd.{fcd_format}" + (".gz" if mode == "gzip" else "")


def _tabular(path: Path) -> bool:
    """sumo_attacks.sumo.fcd.is_tabular: CSV or Parquet, read as a table (not XML)."""
    from sumo_attacks.sumo.fcd import is_tabular  # lazy: loads lxml, when a file is read

    return is_tabular(path)


def find_fcd(folder: Path) -> Path | None:
    """The FCD file of a run folder, whichever format it was written in (None: dropped or never written)."""
    for name in FCD_FILES:
        if (Path(folder) / name).is_file():
            return Path(folder) / name
    return None


def iter_samples(path: Path) -> Iterator:
    """Every FCD sample (sumo_attacks.sumo.fcd.FcdSample) of a CSV or XML file, in file order."""
    if _tabular(path):
        from sumo_attacks.sumo.fcd_csv import iter_samples as iter_csv  # lazy: loads numpy, pyarrow

        return iter_csv(path)
    from sumo_attacks.sumo.fcd import iter_fcd

    return iter_fcd(path)


def phase_metrics(path: Path, phases: Sequence, vehicles=None, first_collision_s: float | None = None) -> list:
    """metrics_from_fcd of either format."""
    if _tabular(path):
        from sumo_attacks.run.fcd_scan import scan  # lazy: loads numpy, pyarrow

        return scan(path, phases).metrics(vehicles, first_collision_s)

    return metrics_from_fcd(path, phases, vehicles, first_collision_s)


def metrics_groups(path: Path, phases: Sequence, targeted: Sequence[str], first_collision_s: float | None,
                   with_all: bool) -> tuple[list, list]:
    """(metrics over all vehicles or [] when not with_all, metrics over the targeted ones), one pass."""
    if _tabular(path):
        from sumo_attacks.run.fcd_scan import scan  # lazy: loads numpy, pyarrow

        from sumo_attacks.run.severity import remember_scan

        moments = scan(path, phases, acceleration=True)
        remember_scan(path, moments)  # the severity's peak deceleration from this pass, not a second read
        return (moments.metrics(None, first_collision_s) if with_all else []), moments.metrics(targeted, first_collision_s)
    from sumo_attacks.sumo.fcd import iter_speed_gap

    everyone = PhaseAccumulator(phases) if with_all else None
    group = PhaseAccumulator(phases, targeted)
    for time_s, vid, speed_mps, gap_m in iter_speed_gap(path):
        group.add(time_s, vid, speed_mps, gap_m)
        if everyone is not None:
            everyone.add(time_s, vid, speed_mps, gap_m)
    return (everyone.result(first_collision_s) if everyone else []), group.result(first_collision_s)
