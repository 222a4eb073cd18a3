"""What a vehicle perceives (true, from SUMO) and what its ACC is made to perceive (by an attack).

`Perception` is the truth around one vehicle at one instant: its own state and the chain of
vehicles ahead of it as SUMO reports them (leader, leader's leader, ...). `Perceived` is the
IDM input (v, s, dv) after an attack has had its way. `History` keeps past perceptions of one
vehicle so delay attacks can look back in time.
"""

from __future__ import annotations

import bisect
import dataclasses
import itertools
import math
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class VehicleState:
    """One vehicle of a leader chain."""

    vehicle_id: str
    speed_mps: float
    gap_m: float  # bumper-to-bumper gap to its own leader; math.inf when SUMO sees none ahead
    length_m: float


@dataclass(frozen=True, slots=True)
class Perception:
    """The truth at `time_s`: chain[0] is the vehicle itself, chain[z] the z-th vehicle ahead."""

    time_s: float
    chain: tuple[VehicleState, ...]
    position_m: float = math.nan  # own lane position, read only for attacks that ask (`needs_position`)

    @property
    def speed_mps(self) -> float:
        """v_i"""
        return self.chain[0].speed_mps

    @property
    def gap_m(self) -> float:
        """s_i"""
        return self.chain[0].gap_m

    @property
    def leader_speed_mps(self) -> float:
        """v_{i-1}; the vehicle's own speed on a free road (so dv = 0)."""
        return self.ahead(1).speed_mps

    def ahead(self, z: int) -> VehicleState:
        """The z-th vehicle ahead, or the farthest one SUMO reported when the chain is shorter."""
        return self.chain[min(z, len(self.chain) - 1)]

    def gap_of(self, z: int) -> float:
        """s_{i-z}: the gap in front of the z-th vehicle ahead (inf past the end of the chain)."""
        return self.chain[z].gap_m if z < len(self.chain) else math.inf


@dataclass(frozen=True, slots=True)
class Perceived:
    """The IDM input an attacked ACC computes with: own speed v, gap s and relative speed dv = v_l - v.

    `forced_speed_mps`, when set, overrides the ACC output itself: the vehicle is commanded to
    that speed (an attacker holding the actuator, e.g. FA in "hold" mode).
    """

    speed_mps: float
    gap_m: float
    relative_speed_mps: float
    forced_speed_mps: float | None = None
    # the leader's acceleration as received over V2V (CACC); None: not corrupted, the truth is used
    leader_accel_mps2: float | None = None

    @classmethod
    def truth(cls, p: Perception) -> "Perceived":
        return cls(p.speed_mps, p.gap_m, p.leader_speed_mps - p.speed_mps)


# The three value types above are built for every read of an attacked vehicle, and a frozen dataclass's
# generated __init__ sets each field through object.__setattr__ (about 1.3 k instructions a field in
# CPython 3.11, measured with callgrind). These __init__s set the same slots through their member
# descriptors (about 0.6 k): the same frozen objects (equality, hash, repr, replace), built faster.
_VEHICLE_STATE_SET = tuple(getattr(VehicleState, f.name).__set__ for f in dataclasses.fields(VehicleState))
_PERCEPTION_SET = tuple(getattr(Perception, f.name).__set__ for f in dataclasses.fields(Perception))
_PERCEIVED_SET = tuple(getattr(Perceived, f.name).__set__ for f in dataclasses.fields(Perceived))
_NO_POSITION = dataclasses.fields(Perception)[2].default


def _vehicle_state_init(self, vehicle_id: str, speed_mps: float, gap_m: float, length_m: float) -> None:
    _set = _VEHICLE_STATE_SET
    _set[0](self, vehicle_id)
    _set[1](self, speed_mps)
    _set[2](self, gap_m)
    _set[3](self, length_m)


def _perception_init(self, time_s: float, chain: tuple, position_m: float = _NO_POSITION) -> None:
    _set = _PERCEPTION_SET
    _set[0](self, time_s)
    _set[1](self, chain)
    _set[2](self, position_m)


def _perceived_init(self, speed_mps: float, gap_m: float, relative_speed_mps: float, forced_speed_mps: float | None = None,
                    leader_accel_mps2: float | None = None) -> None:
    _set = _PERCEIVED_SET
    _set[0](self, speed_mps)
    _set[1](self, gap_m)
    _set[2](self, relative_speed_mps)
    _set[3](self, forced_speed_mps)
    _set[4](self, leader_accel_mps2)


VehicleState.__init__, Perception.__init__, Perceived.__init__ = _vehicle_state_init, _perception_init, _perceived_init


class History:
    """Past perceptions of one vehicle, oldest first, kept for `horizon_s` seconds."""

    def __init__(self, horizon_s: float = math.inf):
        self.horizon_s = horizon_s
        self._times: deque[float] = deque()
        self._items: deque[Perception] = deque()

    def __len__(self) -> int:
        return len(self._items)

    def append(self, p: Perception) -> None:
        times, t = self._times, p.time_s
        if times and t <= times[-1]:
            raise ValueError(f"history must grow in time: {t} after {times[-1]}")
        times.append(t)
        self._items.append(p)
        oldest = t - self.horizon_s - 1.0
        while times and times[0] < oldest:
            times.popleft()
            self._items.popleft()

    def at(self, time_s: float) -> Perception:
        """The latest perception taken at or before `time_s` (the oldest one if none is that old).

        SUMO's clock ticks in whole milliseconds, so with 0.033 s steps the paper's whole-second
        instants floor(t - m) fall between samples: the one just before is taken.
        """
        if not self._items:
            raise LookupError("no perception recorded yet")
        i = bisect.bisect_right(self._times, time_s + 1e-9) - 1
        return self._items[max(i, 0)]

    @property
    def latest(self) -> Perception:
        return self._items[-1]

    def since(self, time_s: float):
        """The perceptions taken after `time_s`, oldest first (an iterator)."""
        i = bisect.bisect_right(self._times, time_s + 1e-9)
        return itertools.islice(self._items, i, None)
