"""A ring run's FCD metrics computed while it runs, from SUMO's own values (sumo_attacks/sumo/fleet.py),
instead of SUMO writing an FCD file for the plug-in to read back.

Each step's vehicles are rounded as SUMO's FCD output prints them (`fcd_digits` decimals, correctly
rounded: `sumo_round`) and reduced by the same vectorised scan as a CSV FCD file
(sumo_attacks/run/fcd_scan.py), in chunks of the same size and rows in the same order, so the
metrics, energy and peak deceleration equal those read from the FCD file SUMO would have written,
to the last bit (tests/test_live_fcd_sumo.py compares them; the ring goldens are unchanged). A run
that keeps its FCD still has SUMO write it; the metrics come from here either way.

Memory: one chunk of rows (CHUNK_ROWS) plus the per-vehicle moments, flat in run length.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from sumo_attacks.run.fcd_scan import FcdScan
from sumo_attacks.sumo.fcd_csv import CHUNK_ROWS
from sumo_attacks.sumo.fleet import Fleet

#: SUMO's default `--precision` (decimals of FCD values)
SUMO_DEFAULT_PRECISION = 2


def fcd_digits(step_length_s: float, precision: int = SUMO_DEFAULT_PRECISION) -> int:
    """The decimals SUMO's FCD prints its values with: `--precision`, raised to 3 when the step is not a
    whole number of centiseconds (measured, SUMO 1.28: 0.033 s steps print 3 decimals, 0.05, 0.1, 0.5 s two)."""
    step_ms = round(step_length_s * 1000)
    return max(precision, 3) if step_ms % 10 else precision


def sumo_round(values: np.ndarray, digits: int) -> np.ndarray:
    """`values` rounded to `digits` decimals as C's printf rounds a double (the exact binary value, ties to
    even), which is what Python's round() does; vectorised, with round() itself for the values that fall
    within a few ulps of a tie, where scaling by 10**digits could round the other way."""
    scale = 10.0 ** digits
    scaled = values * scale
    out = np.rint(scaled) / scale
    near = np.abs(scaled - np.floor(scaled) - 0.5) <= 1e-9 * np.maximum(1.0, np.abs(scaled))
    if near.any():
        for k in np.flatnonzero(near).tolist():
            out[k] = round(float(values[k]), digits)
    return out


class _Codes:
    """The scan's integer code of each id (its index in `ids`), added as they appear."""

    def __init__(self, ids: list[str]):
        self.ids = ids
        self._code: dict[str, int] = {}
        self._last_names: list[str] | None = None
        self._last_codes: list[int] = []

    def __call__(self, names: list[str]) -> list[int]:
        if names == self._last_names:  # the common case: the same vehicles as in the step before
            return self._last_codes
        self._last_names, self._last_codes = names, self._codes(names)
        return self._last_codes

    def _codes(self, names: list[str]) -> list[int]:
        code = self._code
        out = []
        for name in names:
            k = code.get(name)
            if k is None:
                k = code[name] = len(self.ids)
                self.ids.append(name)
            out.append(k)
        return out


class LiveFcd:
    """A step observer: every vehicle's FCD row of each step, reduced as FcdScan reduces a CSV FCD."""

    def __init__(self, phases: Sequence, lookahead_m: float, energy: bool = False, chunk_rows: int = CHUNK_ROWS,
                 precision: int = SUMO_DEFAULT_PRECISION):
        # the step length (the energy's dt, the FCD's decimals) is SUMO's, read at the first step
        self.scan = FcdScan(phases, 0.0 if energy else None, acceleration=True)
        self.precision = precision
        self.digits = precision
        self.lookahead_m = lookahead_m
        self.energy = energy
        self.chunk_rows = chunk_rows
        self._vehicle_codes = _Codes(self.scan.vehicles.ids)
        self._type_codes = _Codes(self.scan.types.ids)
        self._fleet: Fleet | None = None
        self._columns: dict[str, list] = self._empty()
        self._count = 0
        self.samples = 0  # rows reduced (tests: one per vehicle and step)

    def _empty(self) -> dict[str, list]:
        names = ["t", "code", "speed", "gap", "leader", "accel"] + (["type", "electricity", "fuel"] if self.energy else [])
        return {k: [] for k in names}

    def after_step(self, session) -> None:
        if self._fleet is None:
            self._fleet = Fleet(session, self.lookahead_m, self.energy)
            self.digits = fcd_digits(session.step_length_s, self.precision)
            if self.energy:
                self.scan.step_length_s = session.step_length_s
        rows = self._fleet.rows()
        n = len(rows.ids)
        if not n:
            return
        c = self._columns
        c["t"].extend([rows.time_ms] * n)
        c["code"].extend(self._vehicle_codes(rows.ids))
        c["speed"].extend(rows.speed_mps)
        c["gap"].extend(rows.gap_m)
        c["leader"].extend(rows.leader_ids)
        c["accel"].extend(rows.accel_mps2)
        if self.energy:
            c["type"].extend(self._type_codes(rows.types))
            c["electricity"].extend(rows.electricity_wh_per_s)
            c["fuel"].extend(rows.fuel_mg_per_s)
        self._count += n
        if self._count >= self.chunk_rows:
            self._reduce(final=False)

    def _reduce(self, final: bool) -> None:
        """Hand the scan every whole chunk of rows (and with `final` the rest), as `fcd_scan.scan` does."""
        c, d = self._columns, self.digits
        rows = {
            "t": np.asarray(c["t"], dtype=np.int64) / 1000.0,  # whole ms, as float("12.345") parses the label
            "code": np.asarray(c["code"], dtype=np.int64),
            "speed": sumo_round(np.asarray(c["speed"], dtype=float), d),
            "gap": sumo_round(np.asarray(c["gap"], dtype=float), d),
            "accel": sumo_round(np.asarray(c["accel"], dtype=float), d),
        }
        no_leader = np.fromiter((not v for v in c["leader"]), dtype=bool, count=len(c["leader"]))
        rows["has_gap"] = np.isfinite(rows["gap"]) & ~((rows["gap"] < 0) & no_leader)
        if self.energy:
            rows["type"] = np.asarray(c["type"], dtype=np.int64)
            rows["electricity"] = np.nan_to_num(sumo_round(np.asarray(c["electricity"], dtype=float), d))
            rows["fuel"] = np.nan_to_num(sumo_round(np.asarray(c["fuel"], dtype=float), d))
        count, size = self._count, self.chunk_rows
        cut = count if final else count - count % size
        for a in range(0, cut, size):
            self.scan.add({k: v[a:min(a + size, cut)] for k, v in rows.items()})
        self.samples += cut
        self._columns = {k: v[cut:] for k, v in c.items()}
        self._count = count - cut

    def result(self) -> FcdScan:
        """The scan of every row so far (its metrics, energy records and peak deceleration)."""
        if self._count:
            self._reduce(final=True)
        return self.scan

    def peak_decel_mps2(self, since_s: float) -> float:
        """severity.peak_decel_from_fcd of the run's FCD: the largest deceleration of any vehicle at t >= since_s."""
        peak = self.result().peak_decel_mps2(since_s)
        return 0.0 if peak is None else peak
