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

from itertools import chain
from operator import itemgetter
from typing import Sequence

import numpy as np

from sumo_attacks.run.fcd_scan import FcdScan
from sumo_attacks.sumo.fcd_csv import CHUNK_ROWS
from sumo_attacks.sumo.fleet import Fleet, FleetStep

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

    def __call__(self, names) -> list[int]:
        code = self._code
        out = []
        for name in names:
            k = code.get(name)
            if k is None:
                k = code[name] = len(self.ids)
                self.ids.append(name)
            out.append(k)
        return out


def _column(rows: list[tuple], k: int) -> np.ndarray:
    """Value k of every row, as floats."""
    return np.fromiter(map(itemgetter(k), rows), dtype=float, count=len(rows))


def _leaders(leaders: list) -> tuple[np.ndarray, np.ndarray]:
    """(whether SUMO saw a leader, its gap: 0 without one) of getLeader results: (id, gap) pairs, an empty
    id (or no pair) without a leader."""
    n = len(leaders)
    try:  # every result is a pair: at C speed
        has = np.fromiter(map(bool, map(itemgetter(0), leaders)), dtype=bool, count=n)
        return has, np.where(has, np.fromiter(map(itemgetter(1), leaders), dtype=float, count=n), 0.0)
    except (TypeError, IndexError, ValueError):
        has = np.fromiter((bool(lead and lead[0]) for lead in leaders), dtype=bool, count=n)
        return has, np.fromiter((lead[1] if lead and lead[0] else 0.0 for lead in leaders), dtype=float, count=n)


class LiveFcd:
    """A step observer: every vehicle's FCD row of each step, reduced as FcdScan reduces a CSV FCD.

    Each step only keeps the fleet's values (sumo/fleet.py FleetStep); they are turned into columns,
    rounded and coded a chunk at a time."""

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
        self._steps: list[FleetStep] = []  # the steps not yet turned into columns
        self._rest: dict[str, np.ndarray] | None = None  # rows past the last whole chunk, as columns
        self._count = 0  # rows in _rest and _steps
        self.samples = 0  # rows reduced (tests: one per vehicle and step)

    def after_step(self, session) -> None:
        if self._fleet is None:
            self._fleet = Fleet(session, self.lookahead_m, self.energy)
            self.digits = fcd_digits(session.step_length_s, self.precision)
            if self.energy:
                self.scan.step_length_s = session.step_length_s
        step = self._fleet.read()
        if not step.ids:
            return
        self._steps.append(step)
        self._count += len(step.ids)
        if self._count >= self.chunk_rows:
            self._reduce(final=False)

    def _columns(self) -> dict[str, np.ndarray]:
        """The pending steps' rows as the scan's columns, rounded as SUMO's FCD prints them."""
        steps, d = self._steps, self.digits
        codes, types, min_gaps = [], [], []
        last = None
        for step in steps:  # a step's codes are found once while its vehicles stay the same
            if step.ids is not last:
                last = step.ids
                step_codes = self._vehicle_codes(last)
                step_types = self._type_codes(step.types) if self.energy else None
            codes += step_codes
            min_gaps += step.min_gaps_m
            if self.energy:
                types += step_types
        values = list(chain.from_iterable(step.values for step in steps))  # one tuple per row, in fleet.VALUES order
        has_leader, raw_gap = _leaders(list(map(itemgetter(2), values)))
        # SUMO reports the gap minus the follower's minGap; the FCD's leaderGap is bumper to bumper, -1 without a leader
        gap = sumo_round(np.where(has_leader, raw_gap + np.asarray(min_gaps, dtype=float), -1.0), d)
        rows = {
            # whole ms, as float("12.345") parses the label
            "t": np.repeat(np.array([step.time_ms for step in steps], dtype=np.int64),
                           [len(step.ids) for step in steps]) / 1000.0,
            "code": np.asarray(codes, dtype=np.int64),
            "speed": sumo_round(_column(values, 0), d),
            "gap": gap,
            "accel": sumo_round(_column(values, 1), d),
            "has_gap": np.isfinite(gap) & ~((gap < 0) & ~has_leader),
        }
        if self.energy:
            rows["type"] = np.asarray(types, dtype=np.int64)
            rows["fuel"] = np.nan_to_num(sumo_round(_column(values, 3), d))
            rows["electricity"] = np.nan_to_num(sumo_round(_column(values, 4), d))
        self._steps = []
        return rows

    def _reduce(self, final: bool) -> None:
        """Hand the scan every whole chunk of rows (and with `final` the rest), as `fcd_scan.scan` does."""
        rows = self._columns() if self._steps else {}
        if self._rest is not None:
            rows = {k: np.concatenate((v, rows[k])) for k, v in self._rest.items()} if rows else self._rest
        count, size = self._count, self.chunk_rows
        cut = count if final else count - count % size
        for a in range(0, cut, size):
            self.scan.add({k: v[a:min(a + size, cut)] for k, v in rows.items()})
        self.samples += cut
        self._rest = {k: v[cut:] for k, v in rows.items()} if cut < count else None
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
