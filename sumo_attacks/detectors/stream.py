"""One vehicle's observations as arrays, and a detector's alarm over the whole stream at once.

A run records, per watched vehicle and instant, what the detectors read (the truth: own speed,
gap, leader speed; what the ACC received: speed, gap, relative speed), and the detectors then
run over the whole stream after the fact (`Detector.series`), vectorised with numpy where the
per-step monitor did Python per vehicle and step. The per-step monitors stay the reference:
`series` gives, sample for sample, the alarm state and reason `monitor(vid).update` gives on
the same stream (tests/test_detector_series.py compares them on hand-made streams, through
`sumo_attacks.detectors.base.series_by_monitor`).

The helpers below copy Python's own semantics exactly (max/min keep their first argument on a
tie or NaN, `**` is C `pow` element by element), so a vectorised detector computes the very
floats its per-step reference does.
"""

from __future__ import annotations

import math
from itertools import chain, repeat
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from sumo_attacks.core.idm import MIN_GAP_FOR_IDM_M, IdmParams
from sumo_attacks.core.perception import Perceived, Perception
from sumo_attacks.detectors.sensor import noise_at

#: the columns of a recorded observation, in the order `ObservationStream.from_rows` reads them
ROW_FIELDS = ("time_s", "speed_mps", "gap_m", "leader_speed_mps", "rx_speed_mps", "rx_gap_m", "rx_relative_speed_mps", "forced")


@dataclass(frozen=True)
class ObservationStream:
    """Every observation of one vehicle, oldest first (one entry per instant), as float arrays."""

    vehicle_id: str
    idm: IdmParams | None
    time_s: np.ndarray
    speed_mps: np.ndarray  # true own speed
    gap_m: np.ndarray  # true gap to the leader (inf: none seen)
    leader_speed_mps: np.ndarray  # true leader speed (own speed when there is no leader)
    rx_speed_mps: np.ndarray  # received (ACC input) own speed
    rx_gap_m: np.ndarray
    rx_relative_speed_mps: np.ndarray
    forced: np.ndarray  # bool: the attack forced the ACC output at that instant
    _noise: dict = field(default_factory=dict, compare=False, repr=False)  # seed -> the sensor's draws

    def __len__(self) -> int:
        return len(self.time_s)

    def noise(self, seed: int) -> np.ndarray:
        """The on-board sensor's N(0, 1) draws at every instant (n x 3), drawn once per seed: the
        detectors that share a sensor seed share them."""
        if seed not in self._noise:
            self._noise[seed] = noise_at(seed, self.vehicle_id, self.time_s)
        return self._noise[seed]

    @property
    def rx_leader_speed_mps(self) -> np.ndarray:
        return self.rx_speed_mps + self.rx_relative_speed_mps

    @classmethod
    def from_rows(cls, vehicle_id: str, idm: IdmParams | None, rows: Sequence[tuple]) -> "ObservationStream":
        """From rows of ROW_FIELDS (what `observation_row` gives)."""
        width = len(ROW_FIELDS)
        try:  # every row of ROW_FIELDS' length (the recorders' rows): flattened at C speed
            data = np.fromiter(chain.from_iterable(rows), dtype=float, count=len(rows) * width).reshape(len(rows), width)
        except ValueError:  # a row of another length: numpy says which
            data = np.array(rows, dtype=float).reshape(len(rows), width)
        cols = [data[:, i].copy() for i in range(len(ROW_FIELDS))]
        return cls(vehicle_id, idm, *cols[:-1], cols[-1] != 0.0)

    @classmethod
    def from_observations(cls, observations: Sequence) -> "ObservationStream":
        """From per-step `Observation`s of one vehicle (tests)."""
        first = observations[0]
        return cls.from_rows(first.vehicle_id, first.idm, [observation_row(o.truth, o.received) for o in observations])


def observation_row(truth: Perception, received: Perceived) -> tuple:
    """One recorded observation (ROW_FIELDS): cheap enough to take every vehicle and step."""
    return (truth.time_s, truth.speed_mps, truth.gap_m, truth.leader_speed_mps, received.speed_mps, received.gap_m,
            received.relative_speed_mps, received.forced_speed_mps is not None)


@dataclass(frozen=True)
class AlarmSeries:
    """A detector's alarm state and reason after each observation of one stream."""

    on: np.ndarray  # bool, one per observation
    reasons: list[str]  # why it is on ("" when off), one per observation

    def episodes(self, time_s: np.ndarray) -> list[tuple[float, float | None, str]]:
        """(raised at, cleared at or None, reason when raised): what the per-step tracking records."""
        on = np.asarray(self.on, dtype=bool)
        edges = np.flatnonzero(np.diff(np.concatenate(([False], on, [False])).astype(np.int8)))
        out = []
        for start, stop in zip(edges[0::2].tolist(), edges[1::2].tolist()):
            end = float(time_s[stop]) if stop < len(on) else None
            out.append((float(time_s[start]), end, self.reasons[start]))
        return out


# ----------------------------------------------------------------- Python semantics on arrays

def py_max(a, b):
    """Python's max(a, b) element by element: b only where b > a (a on ties and NaN)."""
    return np.where(b > a, b, a)


def py_min(a, b):
    """Python's min(a, b) element by element: b only where b < a."""
    return np.where(b < a, b, a)


def py_pow(base: np.ndarray, exponent: float) -> np.ndarray:
    """base ** exponent as Python computes it (C pow per element; numpy's own power may differ
    in the last bit, or take sqrt for 0.5)."""
    values = np.asarray(base, dtype=float)
    return np.fromiter(map(pow, values.ravel().tolist(), repeat(exponent)), dtype=float, count=values.size).reshape(values.shape)


def idm_acceleration(p: IdmParams, speed_mps: np.ndarray, gap_m: np.ndarray, relative_speed_mps: np.ndarray,
                     free: np.ndarray | None = None) -> np.ndarray:
    """sumo_attacks.core.idm.idm_acceleration_mps2 over arrays, float for float (`free`: the
    free-road term 1 - (v / v_d)^delta when already computed for these speeds)."""
    if free is None:
        free = idm_free_term(p, speed_mps)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        gap = py_max(gap_m, MIN_GAP_FOR_IDM_M)
        dynamic = p.tau_s * speed_mps - speed_mps * relative_speed_mps / (2.0 * math.sqrt(p.accel_mps2 * p.decel_mps2))
        desired = p.min_gap_m + py_max(0.0, dynamic)
        interacting = p.accel_mps2 * (free - py_pow(desired / gap, 2))
    return np.where(np.isinf(gap_m), p.accel_mps2 * free, interacting)


def idm_free_term(p: IdmParams, speed_mps: np.ndarray) -> np.ndarray:
    return 1.0 - py_pow(py_max(speed_mps, 0.0) / p.desired_speed_mps, p.delta)
