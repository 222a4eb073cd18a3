"""Every vehicle's state after each step, read through the session's subscriptions: what SUMO's
FCD output writes, at the same instant and under the same time label, without SUMO writing it.

A ring run's metrics come from here (sumo_attacks/run/live_fcd.py) instead of SUMO writing an FCD
file for the plug-in to read back (issue 12: the FCD's writing and reading were most of a ring
run's time). The values are SUMO's own: speed, acceleration, type, the leader within the lookahead
(SUMO's `getLeader`, the FCD's `leaderID`/`leaderGap`, its gap bumper to bumper), and with
`energy` the emission model's fuel (mg/s) and electricity (Wh/s) rates.

The FCD labels the state after the step from t to t + dt with time t (measured on the ring: every
value of TraCI's state after a step equals the FCD's row of the step's start to the FCD's rounding);
`read` gives that label.
"""

from __future__ import annotations

from operator import itemgetter
from typing import NamedTuple

from sumo_attacks.sumo.connection import traci_constants

#: the order of a vehicle's values in FleetStep.values (the last two with energy only)
VALUES = ("speed_mps", "accel_mps2", "leader", "fuel_mg_per_s", "electricity_wh_per_s")


class FleetStep(NamedTuple):
    """One step's vehicles, in SUMO's FCD order (by id as a string).

    `ids`, `types` and `min_gaps_m` are the same objects from step to step while the vehicles stay
    the same, so a reader can cache what it derives from them. `values[k]` is vehicle k's tuple in
    VALUES order; its leader is SUMO's getLeader result: (leader id, gap minus the follower's minGap),
    with an empty id when no leader is in range."""

    time_ms: int  # the FCD's time label of the step, in whole milliseconds
    ids: tuple[str, ...]
    values: list[tuple]
    types: list[str]  # each vehicle's vType id (as it joined)
    min_gaps_m: list[float]  # each vehicle's minGap: SUMO's leader gap plus it is the FCD's leaderGap


class Fleet:
    """Keeps every vehicle of a session subscribed to the FCD's variables until it leaves.

    A vehicle's type and minGap are read once, when it joins (nothing in a ring run changes them)."""

    def __init__(self, session, lookahead_m: float, energy: bool = False):
        tc = traci_constants()
        self.session = session
        self.lookahead_m = lookahead_m
        self.energy = energy
        wanted = {tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_LEADER}
        if energy:
            wanted |= {tc.VAR_FUELCONSUMPTION, tc.VAR_ELECTRICITYCONSUMPTION}
        self.variables = frozenset(wanted)
        # one C-level lookup of a vehicle's values per step, in VALUES order
        self._values = itemgetter(tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_LEADER,
                                  *((tc.VAR_FUELCONSUMPTION, tc.VAR_ELECTRICITYCONSUMPTION) if energy else ()))
        self._type: dict[str, str] = {}
        self._min_gap_m: dict[str, float] = {}
        self._started = False
        self._last: tuple = ((), [], [])  # the last ids, their types and minGaps

    def _join(self, vehicle_ids) -> None:
        session = self.session
        for vid in vehicle_ids:
            session.keep_subscribed(vid, self.variables, self.lookahead_m)
            self._type[vid] = session.vehicle_type(vid)
            self._min_gap_m[vid] = session.min_gap_m(vid)

    def read(self) -> FleetStep:
        """This step's vehicles (call once per step, after SUMO moved)."""
        session = self.session
        if not self._started:  # vehicles already in the network when the recording starts
            self._join(session.vehicle_ids())
            self._started = True
        else:
            self._join(session.departed_ids())
        for vid in session.arrived_ids():
            session.let_go(vid)
            self._type.pop(vid, None)
            self._min_gap_m.pop(vid, None)
        dt_ms = round(session.step_length_s * 1000)
        # a result without the fleet's variables (not seen in SUMO) is left out
        ids, values = session.kept_values(self._values)
        if ids is not self._last[0]:
            self._last = (ids, [self._type[vid] for vid in ids], [self._min_gap_m[vid] for vid in ids])
        _, types, min_gaps = self._last
        return FleetStep(round(session.time_s * 1000) - dt_ms, ids, values, types, min_gaps)
