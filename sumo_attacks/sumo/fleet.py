"""Every vehicle's state after each step, read through the session's subscriptions: what SUMO's
FCD output writes, at the same instant and under the same time label, without SUMO writing it.

A ring run's metrics come from here (sumo_attacks/run/live_fcd.py) instead of SUMO writing an FCD
file for the plug-in to read back (issue 12: the FCD's writing and reading were most of a ring
run's time). The values are SUMO's own: speed, acceleration, type, the leader within the lookahead
(SUMO's `getLeader`, the FCD's `leaderID`/`leaderGap`, its gap bumper to bumper), and with
`energy` the emission model's fuel (mg/s) and electricity (Wh/s) rates.

The FCD labels the state after the step from t to t + dt with time t (measured on the ring: every
value of TraCI's state after a step equals the FCD's row of the step's start to the FCD's rounding);
`rows` gives that label.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from operator import itemgetter

from sumo_attacks.sumo.connection import traci_constants


@dataclass
class FleetRows:
    """One step's vehicles, in SUMO's FCD order (by id as a string); the columns are plain lists."""

    time_ms: int  # the FCD's time label of the step, in whole milliseconds
    ids: list[str] = field(default_factory=list)
    types: list[str] = field(default_factory=list)  # with energy only
    speed_mps: list[float] = field(default_factory=list)
    accel_mps2: list[float] = field(default_factory=list)
    leader_ids: list[str] = field(default_factory=list)  # "" without a leader in range
    gap_m: list[float] = field(default_factory=list)  # bumper to bumper; -1 without a leader (as the FCD)
    fuel_mg_per_s: list[float] = field(default_factory=list)
    electricity_wh_per_s: list[float] = field(default_factory=list)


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
        # one C-level lookup of a vehicle's values per step, in the order rows() unpacks them
        self._values = itemgetter(tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_LEADER,
                                  *((tc.VAR_FUELCONSUMPTION, tc.VAR_ELECTRICITYCONSUMPTION) if energy else ()))
        self._type: dict[str, str] = {}
        self._min_gap_m: dict[str, float] = {}
        self._started = False

    def _join(self, vehicle_ids) -> None:
        session = self.session
        for vid in vehicle_ids:
            session.keep_subscribed(vid, self.variables, self.lookahead_m)
            self._type[vid] = session.vehicle_type(vid)
            self._min_gap_m[vid] = session.min_gap_m(vid)

    def rows(self) -> FleetRows:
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
        found = session.kept_results()
        try:
            values = list(map(self._values, [r for _, r in found]))
        except KeyError:  # a result without the fleet's variables (not seen in SUMO): left out, as before
            wanted = self.variables
            found = [(vid, r) for vid, r in found if wanted <= r.keys()]
            values = list(map(self._values, [r for _, r in found]))
        ids = [vid for vid, _ in found]
        columns = list(zip(*values)) if values else [()] * (5 if self.energy else 3)
        leaders = columns[2]
        min_gap = self._min_gap_m
        out = FleetRows(
            round(session.time_s * 1000) - dt_ms,
            ids=ids,
            speed_mps=list(columns[0]),
            accel_mps2=list(columns[1]),
            leader_ids=[lead[0] if lead else "" for lead in leaders],
            # SUMO reports the gap minus the follower's minGap; the FCD's leaderGap is bumper to bumper
            gap_m=[lead[1] + min_gap[vid] if lead and lead[0] else -1.0 for vid, lead in zip(ids, leaders)],
        )
        if self.energy:  # the type only picks the electric vehicles out for the energy
            vtype = self._type
            out.types = [vtype[vid] for vid in ids]
            out.fuel_mg_per_s = list(columns[3])
            out.electricity_wh_per_s = list(columns[4])
        return out
