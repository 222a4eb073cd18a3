"""The phases a run's metrics are measured over: pre, during (the attack window or windows), post.

On a ring scenario the phases are the scenario file's (sumo_attacks/run/scenario.py keeps them
following the attack window); on a user's network they come from the schedule: pre = [begin,
first window), during = the union of the windows (the gaps between windows are not in it),
post = [last window end, end], each clipped to [begin, end], the span the run observed: a phase
outside it is empty (start_s == end_s, no samples, valid false), never one that ends before it
starts (a window that ended before an attach, a run whose vehicles had all left before a window).
"""

from __future__ import annotations

from sumo_attacks.core.schedule import Schedule
from sumo_attacks.core.schedule import Phase


class WindowsPhase:
    """The `during` phase of a schedule: the union of its windows (a Phase-like)."""

    def __init__(self, schedule: Schedule, name: str = "during", start_s: float | None = None, end_s: float | None = None):
        self.name = name
        self.start_s = schedule.first_start_s if start_s is None else start_s
        self.end_s = schedule.last_end_s if end_s is None else end_s
        self.windows = schedule.windows

    def contains(self, time_s: float) -> bool:
        return any(start <= time_s < end for start, end in self.windows)


def phases_for(schedule: Schedule, begin_s: float, end_s: float) -> list:
    """pre = [begin, first window), during = the window(s), post = [last window end, end], within [begin, end]."""
    end_s = max(end_s, begin_s)

    def clip(time_s: float) -> float:
        return min(max(time_s, begin_s), end_s)

    first, last = clip(schedule.first_start_s), clip(schedule.last_end_s)
    return [
        Phase("pre", begin_s, first),
        WindowsPhase(schedule, start_s=first, end_s=last),
        Phase("post", last, end_s),
    ]
