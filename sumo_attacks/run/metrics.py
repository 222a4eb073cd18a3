"""The paper's metrics per phase: V_avg, mean VSD, mean SSD, mean THW, and the first collision.

    VSD_i = sqrt(1/T sum_t (v_i,t - mean v_i)^2)      mean VSD = 1/N sum_i VSD_i
    SSD_i = sqrt(1/T sum_t (s_i,t - mean s_i)^2)      mean SSD = 1/N sum_i SSD_i
    V_avg = 1/N sum_i mean v_i                         THW = 1/N sum_i mean_t (s_i,t / v_i,t)

s is the bumper-to-bumper gap to the leader. A sample's THW counts only while the vehicle
moves faster than MIN_SPEED_FOR_THW_MPS (s / v is unbounded at a standstill). A phase that
ends after the first collision is invalid: the paper prints '---' for it; so is a phase without
any sample (no vehicle in it, or empty: phases clipped to the run, sumo_attacks/run/phases.py).

The accumulator streams (one pass, Welford's update), so an FCD file is never held in memory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from sumo_attacks.core.schedule import Phase

MIN_SPEED_FOR_THW_MPS = 0.1

METRIC_COLUMNS = ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s")


class _Running:
    """Count, mean and sum of squared deviations of a stream (Welford)."""

    __slots__ = ("n", "mean", "m2")

    def __init__(self) -> None:
        self.n = 0
        self.mean = 0.0
        self.m2 = 0.0

    def add(self, x: float) -> None:
        self.n += 1
        d = x - self.mean
        self.mean += d / self.n
        self.m2 += d * (x - self.mean)

    @property
    def std(self) -> float:
        """Population standard deviation (1/T), as the paper defines VSD and SSD."""
        return math.sqrt(self.m2 / self.n) if self.n else math.nan


@dataclass(frozen=True)
class PhaseMetrics:
    phase: str
    start_s: float
    end_s: float
    v_avg_mps: float
    vsd_mean_mps: float
    ssd_mean_m: float
    thw_mean_s: float
    vehicles: int
    valid: bool

    def row(self) -> dict:
        return {
            "phase": self.phase,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "v_avg_mps": self.v_avg_mps,
            "vsd_mean_mps": self.vsd_mean_mps,
            "ssd_mean_m": self.ssd_mean_m,
            "thw_mean_s": self.thw_mean_s,
            "valid": self.valid,
        }


class PhaseAccumulator:
    """Feed (time, vehicle, speed, gap) samples in any order; read per-phase metrics at the end."""

    def __init__(self, phases: Sequence[Phase], vehicles: Iterable[str] | None = None):
        self.phases = tuple(phases)
        self.vehicles = set(vehicles) if vehicles is not None else None
        self._speed: list[dict[str, _Running]] = [{} for _ in self.phases]
        self._gap: list[dict[str, _Running]] = [{} for _ in self.phases]
        self._thw: list[dict[str, _Running]] = [{} for _ in self.phases]
        # (start, end, speed, gap, thw) per phase: the hot loop reads plain floats and dicts
        self._slots = [
            (p.start_s, p.end_s, getattr(p, "windows", None), self._speed[i], self._gap[i], self._thw[i])
            for i, p in enumerate(self.phases)
        ]

    def add(self, time_s: float, vehicle_id: str, speed_mps: float, gap_m: float | None) -> None:
        if self.vehicles is not None and vehicle_id not in self.vehicles:
            return
        has_gap = gap_m is not None and math.isfinite(gap_m)
        for start_s, end_s, windows, speeds, gaps, thws in self._slots:
            if not start_s <= time_s < end_s:  # half-open, as Phase.contains
                continue
            if windows is not None and not any(a <= time_s < b for a, b in windows):
                continue  # between two windows of a schedule: not in its `during` phase
            running = speeds.get(vehicle_id)
            if running is None:
                running = speeds[vehicle_id] = _Running()
            running.add(speed_mps)
            if has_gap:
                running = gaps.get(vehicle_id)
                if running is None:
                    running = gaps[vehicle_id] = _Running()
                running.add(gap_m)
                if speed_mps > MIN_SPEED_FOR_THW_MPS:
                    running = thws.get(vehicle_id)
                    if running is None:
                        running = thws[vehicle_id] = _Running()
                    running.add(gap_m / speed_mps)

    def result(self, first_collision_s: float | None = None) -> list[PhaseMetrics]:
        out = []
        for i, phase in enumerate(self.phases):
            speeds, gaps, thws = self._speed[i], self._gap[i], self._thw[i]
            out.append(
                PhaseMetrics(
                    phase=phase.name,
                    start_s=phase.start_s,
                    end_s=phase.end_s,
                    v_avg_mps=_mean(r.mean for r in speeds.values()),
                    vsd_mean_mps=_mean(r.std for r in speeds.values()),
                    ssd_mean_m=_mean(r.std for r in gaps.values()),
                    thw_mean_s=_mean(r.mean for r in thws.values()),
                    vehicles=len(speeds),
                    # a phase without a sample (empty, or no vehicle in it) has no numbers to trust
                    valid=bool(speeds) and (first_collision_s is None or phase.end_s <= first_collision_s),
                )
            )
        return out


def _mean(values: Iterable[float]) -> float:
    vals = [v for v in values if not math.isnan(v)]
    return sum(vals) / len(vals) if vals else math.nan


def metrics_from_fcd(
    fcd_path: Path,
    phases: Sequence[Phase],
    vehicles: Iterable[str] | None = None,
    first_collision_s: float | None = None,
) -> list[PhaseMetrics]:
    """Per-phase metrics of an FCD file, streamed. Needs `speed`, and `leaderGap` for s and THW."""
    from sumo_attacks.sumo.fcd import iter_speed_gap  # lazy: loads lxml

    acc = PhaseAccumulator(phases, vehicles)
    add = acc.add
    for time_s, vehicle_id, speed_mps, gap_m in iter_speed_gap(fcd_path):
        add(time_s, vehicle_id, speed_mps, gap_m)
    return acc.result(first_collision_s)
