"""The phases a run's metrics are measured over: pre, during (the attack window or windows), post.

On a ring scenario the phases are the scenario file's (sumo_attacks/run/scenario.py keeps them
following the attack window); on a user's network they come from the schedule: pre = [begin,
first window), during = the union of the windows (the gaps between windows are not in it),
post = [last window end, end].
"""

from __future__ import annotations

from sumo_attacks.core.schedule import Schedule
from sumo_attacks.core.schedule import Phase


class WindowsPhase:
    """The `during` phase of a schedule: the union of its windows (a Phase-like)."""

    def __init__(self, schedule: Schedule, name: str = "during"):
        self.name = name
        self.start_s = schedule.first_start_s
        self.end_s = schedule.last_end_s
        self.windows = schedule.windows

    def contains(self, time_s: float) -> bool:
        return any(start <= time_s < end for start, end in self.windows)


def phases_for(schedule: Schedule, begin_s: float, end_s: float) -> list:
    """pre = [begin, first window), during = the window(s), post = [last window end, end]."""
    return [
        Phase("pre", begin_s, schedule.first_start_s),
        WindowsPhase(schedule),
        Phase("post", schedule.last_end_s, end_s),
    ]
