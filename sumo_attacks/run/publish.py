"""Publishing a finished run: its outputs move from the work folder into the run folder.

run.json goes last and marks the run complete (docs/outputs.md): a folder without it is
unfinished. The previous run's run.json is removed before any new output is moved in, so a
folder never shows a mix of two runs as finished.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from sumo_attacks.run.outputs import collisions_csv, csv_text, json_text, metrics_csv, move_atomic, write_text_atomic

SUMOCFG_METRICS_COLUMNS = ("group", "phase", "start_s", "end_s", "v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s",
                           "vehicles", "valid")


def publish_run(out_dir: Path, work: Path, summary: dict, collisions, measured, observers: Sequence, first: float | None) -> None:
    # the previous run.json goes first: from here on the folder holds no finished run until the
    # new run.json is written, last
    (out_dir / "run.json").unlink(missing_ok=True)
    if measured.devices is not None:
        measured.devices.publish(out_dir, work, measured.energy_rows)
    for observer in observers:
        if hasattr(observer, "describe"):  # recorded, so run.json says e.g. that a run was mitigated
            summary.setdefault("controllers", []).append(observer.describe())
        if hasattr(observer, "finish"):
            observer.finish(out_dir, first, collisions)
    from sumo_attacks.run.fcd_metrics import FCD_FILES

    for name in FCD_FILES:  # the previous run's FCD, whatever its format, does not outlive it
        (out_dir / name).unlink(missing_ok=True)
    if measured.fcd_file is not None:
        move_atomic(work / measured.fcd_file, out_dir / measured.fcd_file)
    if (work / "sumo.log").is_file():
        move_atomic(work / "sumo.log", out_dir / "sumo.log")
    write_text_atomic(out_dir / "collisions.csv", collisions_csv(collisions))
    if measured.metrics_rows is not None:
        write_text_atomic(out_dir / "metrics.csv", csv_text(SUMOCFG_METRICS_COLUMNS, measured.metrics_rows))
    elif measured.device_rows is not None:
        from sumo_attacks.run.devices import metrics_csv_with_devices

        write_text_atomic(out_dir / "metrics.csv", metrics_csv_with_devices(measured.metrics, measured.device_rows))
    elif measured.metrics:
        write_text_atomic(out_dir / "metrics.csv", metrics_csv(measured.metrics))
    write_text_atomic(out_dir / "run.json", json_text(summary))
