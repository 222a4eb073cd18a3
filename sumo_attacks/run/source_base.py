"""What every source of a run (sumo_attacks/run/sources.py, run/platoon.py) hands the runner:
how SUMO is started and when the run is over (`Prepared`), and what was measured (`Measured`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from sumo_attacks.run.metrics import PhaseMetrics
from sumo_attacks.sumo.fcd import FCD_ATTRIBUTES

#: options every run gives SUMO (docs/porting.md lists them for `attach` users)
COLLISION_OPTIONS = ("--collision.action", "warn", "--collision.mingap-factor", "0")


@dataclass
class Prepared:
    sumo_args: list[str]
    finished: Callable[[Any], bool]  # (session) -> the run is over
    collisions_file: Path
    observers: list = field(default_factory=list)
    engine_options: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)  # about the inputs, logged once SUMO has started on them
    after_close: Callable[[], None] = lambda: None  # puts SUMO's files in place (run/sumo_outputs.py)


@dataclass
class Measured:
    metrics: list[PhaseMetrics]
    targeted: list[PhaseMetrics]
    attacked: Sequence[str]
    device_rows: list[dict] | None = None
    energy_rows: list[dict] = field(default_factory=list)
    metrics_rows: list[dict] | None = None  # rows with extra columns (sumocfg: group, vehicles)
    devices: Any = None
    fcd_file: str | None = None  # the FCD file of the work folder the run folder keeps (None: none, or dropped)


def fcd_options(path: Path, lookahead_m: float, extra_attributes: Sequence[str] = (),
                attributes: Sequence[str] = FCD_ATTRIBUTES) -> list[str]:
    return [
        "--fcd-output", str(path),
        "--fcd-output.attributes", ",".join(tuple(attributes) + tuple(extra_attributes)),
        "--fcd-output.max-leader-distance", f"{lookahead_m:g}",
    ]
