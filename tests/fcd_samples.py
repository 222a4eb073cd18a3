"""The FCD samples of a run's fcd.csv, keyed by (vehicle id, time as written), for the SUMO tests that
compare a run with plain SUMO sample by sample."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Callable


def speed_and(fcd: Path, column: str, cast: Callable[[str], object] = float) -> dict[tuple[str, str], tuple[float, object]]:
    """(vehicle id, timestep_time) -> (its speed, its `column` cast), for every sample with a speed."""
    with open(fcd, newline="") as f:
        return {(row["vehicle_id"], row["timestep_time"]): (float(row["vehicle_speed"]), cast(row[column]))
                for row in csv.DictReader(f, delimiter=";") if row["vehicle_speed"]}


def plain_and_commanded_truth(settings: dict, folder: Path, column: str, cast: Callable[[str], object] = float):
    """Plain SUMO (`none`) and the commanded truth (`truth --command-truth`) of the same run settings:
    (the truth's RunResult, plain SUMO's samples, the truth's samples), as speed_and gives them."""
    from sumo_attacks.run.runner import run_settings

    plain = run_settings({**settings, "attack": "none"}, folder / "plain")
    truth = run_settings({**settings, "attack": "truth", "command_truth": True}, folder / "truth")
    return truth, speed_and(plain.out_dir / "fcd.csv", column, cast), speed_and(truth.out_dir / "fcd.csv", column, cast)
