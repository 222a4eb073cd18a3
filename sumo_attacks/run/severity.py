"""Severity of one run (ComFASE/SUFI classes, sumo_attacks/core/severity.py), as a step observer.

It watches what the attack controller hands the taken-over vehicles (its command hooks): the run
*deviates* from the attack-free one as soon as one of them receives anything but the truth or is
forced to a speed (the controller with true data follows SUMO's own IDM to 1e-9 m/s,
tests/test_controller_sumo.py, so a run whose attack never changed an input is the attack-free
run). The peak deceleration is the largest deceleration of any vehicle in SUMO's FCD
(`acceleration`) from the attack's first onset to the end (a ring run's FCD as read live,
sumo_attacks/run/live_fcd.py: the file's numbers; else the run's FCD file); without FCD, the
largest commanded deceleration of the taken-over vehicles. A collision of the run is the class `collision`.
Written as `severity.csv` (one row) and a `severity` entry of run.json's `controllers`.
"""

from __future__ import annotations

import gzip
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from sumo_attacks.core import severity
from sumo_attacks.core.perception import Perceived, Perception
from sumo_attacks.run.outputs import csv_text, write_text_atomic
from sumo_attacks.sumo.fcd import is_tabular, read_collisions

SEVERITY_FILE = "severity.csv"
SEVERITY_COLUMNS = ("severity", "peak_decel_mps2", "peak_decel_source", "collided", "deviated", "onset_s",
                    "negligible_decel_mps2", "benign_decel_mps2")
#: |received - truth| above this is a deviation (SUMO's own noise-free numbers agree to far less)
DEVIATION_TOLERANCE = 1e-9


def _differs(received: float, true: float) -> bool:
    """A received value is not the truth: beyond DEVIATION_TOLERANCE (equal infinities are no deviation)."""
    return not (received == true or abs(received - true) <= DEVIATION_TOLERANCE)


@dataclass
class SeverityObserver:
    fcd_file: Path | None  # the run's FCD (in the work folder); None or missing: commanded decelerations
    collisions_file: Path | None
    onset_s: float | None  # the first window's start (None: from the run's start)
    thresholds: severity.SeverityThresholds = field(default_factory=severity.SeverityThresholds)
    #: a further deviation test (the platoon's CACC law: a falsified leader acceleration it feeds forward)
    deviated_by: Callable[[], bool] | None = None
    #: the run's FCD read live (sumo_attacks/run/live_fcd.py): since_s -> its peak deceleration; used before fcd_file
    peak_decel_from: Callable[[float], float] | None = None

    deviated: bool = field(default=False, init=False)
    _commanded_decel: float = field(default=0.0, init=False)
    _result: dict | None = field(default=None, init=False)

    def attach(self, controller) -> None:
        if controller is None:
            return
        controller.add_command_hook(self._command_hook)

    def _command_hook(self, vid: str, truth: Perception, received: Perceived, accel: float) -> None:
        """observe(truth, received, accel), as the controller calls its hooks (one call per command)."""
        if not self.deviated:
            self.observe(truth, received, accel)
        elif -accel > self._commanded_decel:
            self._commanded_decel = -accel

    def observe(self, truth: Perception, received: Perceived, accel: float) -> None:
        if not self.deviated:
            own_speed = truth.speed_mps  # the truth's (v, s, dv), as Perceived.truth gives it
            self.deviated = received.forced_speed_mps is not None or (
                _differs(received.speed_mps, own_speed) or _differs(received.gap_m, truth.gap_m)
                or _differs(received.relative_speed_mps, truth.leader_speed_mps - own_speed))
        if -accel > self._commanded_decel:
            self._commanded_decel = -accel

    def after_step(self, session) -> None:
        pass

    def result(self) -> dict:
        if self._result is None:
            collided = False
            if self.collisions_file is not None and Path(self.collisions_file).is_file():
                collided = bool(read_collisions(Path(self.collisions_file)))
            if self.peak_decel_from is not None:
                peak, source = self.peak_decel_from(-math.inf if self.onset_s is None else self.onset_s - 1e-9), "fcd"
            elif self.fcd_file is not None and Path(self.fcd_file).is_file():
                peak, source = peak_decel_from_fcd(Path(self.fcd_file), self.onset_s), "fcd"
            else:
                peak, source = self._commanded_decel, "commanded"
            th = self.thresholds
            if not self.deviated and self.deviated_by is not None:
                self.deviated = bool(self.deviated_by())
            self._result = {
                "severity": severity.classify(peak, collided, self.deviated, th), "peak_decel_mps2": peak,
                "peak_decel_source": source, "collided": collided, "deviated": self.deviated,
                "onset_s": self.onset_s if self.onset_s is not None else math.nan,
                "negligible_decel_mps2": th.negligible_decel_mps2, "benign_decel_mps2": th.benign_decel_mps2,
            }
        return self._result

    def describe(self) -> dict:
        return {"kind": "severity", **self.result()}

    def finish(self, out_dir: Path, first_collision_s: float | None, collisions=()) -> None:
        write_text_atomic(Path(out_dir) / SEVERITY_FILE, csv_text(SEVERITY_COLUMNS, [self.result()]))


_TIME = re.compile(r'<timestep\s+time="([^"]+)"')
_CHUNK, _OVERLAP = 1 << 22, 64
_DECEL = re.compile(r'acceleration="-([0-9.]+)')


#: (path, size, mtime) of a CSV FCD -> the metrics' scan of it (sumo_attacks/run/fcd_scan.py), which
#: read the accelerations too: the peak deceleration comes from that pass instead of a second read
_SCANNED: dict[tuple, object] = {}


def _file_key(path: Path) -> tuple:
    st = Path(path).stat()
    return str(Path(path).resolve()), st.st_size, st.st_mtime_ns


def remember_scan(path: Path, scan) -> None:
    """Keep the metrics' scan of a run's CSV FCD for peak_decel_from_fcd (one entry: the latest run)."""
    _SCANNED.clear()
    _SCANNED[_file_key(path)] = scan


def peak_decel_from_fcd(path: Path, since_s: float | None) -> float:
    """The largest deceleration (m/s^2, >= 0) of any vehicle in an FCD file at or after `since_s`.

    A line scan, not an XML parse (a tenth of the time on a ring run): the file is the run's own,
    written by SUMO into the work folder one element per line, never a user's file. A CSV file the
    metrics have just scanned (remember_scan) is not read again."""
    since = -math.inf if since_s is None else since_s - 1e-9
    if is_tabular(path):  # CSV or Parquet
        scanned = _SCANNED.pop(_file_key(path), None) if _SCANNED else None
        peak = scanned.peak_decel_mps2(since) if scanned is not None else None
        return peak if peak is not None else _peak_decel_from_csv(Path(path), since)
    peak = 0.0
    on = since == -math.inf
    with open(path, "rb") as f:
        packed = f.read(2) == b"\x1f\x8b"  # SUMO's fcd.xml.gz (--fcd gzip of an XML FCD)
    with (gzip.open(path, "rt", encoding="utf-8", errors="replace") if packed
          else open(path, encoding="utf-8", errors="replace")) as f:
        if not on:
            for line in f:
                m = _TIME.search(line)
                if m is not None and float(m.group(1)) >= since:
                    break
        tail = ""
        while True:
            chunk = f.read(_CHUNK)
            if not chunk:
                break
            text = tail + chunk  # the overlap may count a value twice: harmless for a maximum
            for value in _DECEL.findall(text):
                peak = max(peak, float(value))
            tail = text[-_OVERLAP:]
    return peak


def _peak_decel_from_csv(path: Path, since: float) -> float:
    """peak_decel_from_fcd of SUMO's CSV FCD (`vehicle_acceleration`), streamed in record batches."""
    import numpy as np

    from sumo_attacks.sumo.fcd_csv import ACCELERATION, TIME, _batches, _floats  # lazy: loads numpy, pyarrow

    peak = 0.0
    for batch in _batches(path, [TIME, ACCELERATION], 1 << 19):
        t, a = _floats(batch, TIME), _floats(batch, ACCELERATION)
        keep = (t >= since) & np.isfinite(a)
        if keep.any():
            peak = max(peak, float(-a[keep].min()))
    return max(peak, 0.0)
