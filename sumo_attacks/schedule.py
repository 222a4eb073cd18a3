"""When an attack is on: one or more windows [start_s, end_s)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Schedule:
    windows: tuple[tuple[float, float], ...]

    @classmethod
    def single(cls, start_s: float, end_s: float) -> "Schedule":
        return cls(((start_s, end_s),))

    def active(self, time_s: float) -> bool:
        return any(start <= time_s < end for start, end in self.windows)

    def recording(self, time_s: float, history_s: float) -> bool:
        """True while past perceptions must be kept: from history_s before a window to its end."""
        return any(start - history_s - 1.0 <= time_s < end for start, end in self.windows)

    @property
    def first_start_s(self) -> float:
        return min(start for start, _ in self.windows)
