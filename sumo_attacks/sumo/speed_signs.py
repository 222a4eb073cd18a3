"""A variable speed sign's next step, foreseen (part of sumo/own_model.py's speed cap).

SUMO runs a sign's step at the start of the simulation step at its time, before it moves anything;
the plug-in commands that step before (a step listener runs at the end of the step before), so it
would read the lane's old limit. An IDM car at 30 m/s commanded for the old limit of a sign that
switched to 8 m/s was stopped by SUMO's own safe speed from 29.91 to 0.65 m/s in one 0.5 s step
(-58.5 m/s2), where plain SUMO brakes at its emergency deceleration (9 m/s2) to 25.41
(tests/test_speed_limit_drop_sumo.py). So the signs of the loaded additional files are read
(sumo/loaded_inputs.py), and in the step before a sign's step its lanes get their new limit at once
(`lane.setMaxSpeed`, the value SUMO sets again before it moves anything): SUMO's own model asked in
that step (getFollowSpeed: IDM's desired speed is the lane's limit) plans with it, and the vehicles
on those lanes are capped by it. SUMO skips a step whose time is no step's start (measured, 1.28:
steps of 0.5 s, a sign's steps at 50.25 and 100.2 s never set their speed), and so does this. A step
without a speed sets the lanes' own speed (the net's) again.
"""

from __future__ import annotations


class SpeedSigns:
    """The speed signs of one session (composition: its OwnModel owns one)."""

    def __init__(self, session, inputs):
        self._session = session
        self._inputs = inputs  # sumo/loaded_inputs.py's LoadedInputs (read in one pass when first asked)
        self._lanes: dict[str, dict[int, float]] | None = None  # lane -> its signs' {time in ms: speed}
        self._at: dict[int, list[tuple[str, float]]] = {}  # time in ms -> the (lane, speed) the signs set then
        self._set_ms: int | None = None  # the step whose signs' steps were set early

    def any(self) -> bool:
        """Whether the loaded files have a sign with a step to foresee (read on the first call)."""
        if self._lanes is None:
            self._lanes = self._inputs.speed_signs()
            for lane, steps in self._lanes.items():
                for time_ms, speed in steps.items():
                    self._at.setdefault(time_ms, []).append((lane, speed))
        return bool(self._lanes)

    def cap(self, vehicle_id: str, read, cap_mps: float) -> float:
        """The vehicle's speed cap in the next step: its allowed speed under its lane's new limit when a sign's
        step on that lane starts the next step (asked of SUMO after the limit is set: its speedFactor, its
        maxSpeed and a lower speed of its vClass on the lane hold as in SUMO's own step), else cap_mps.
        `read`: the session's reading of the vehicle in this step (vehicle id, lane, ...), if it is this one's."""
        session = self._session
        now_ms = round(session.time_s * 1000.0)
        if self._set_ms != now_ms:
            self._set_early(now_ms)
        lane = read[1] if read is not None and read[0] == vehicle_id else session._api.vehicle.getLaneID(vehicle_id)
        if now_ms not in self._lanes.get(lane, ()):
            return cap_mps
        return session._api.vehicle.getAllowedSpeed(vehicle_id)

    def _set_early(self, now_ms: int) -> None:
        """The lanes' limits of the signs' steps that start the next step, set now (once per step)."""
        self._set_ms = now_ms
        lane_api = self._session._api.lane
        for lane, speed in self._at.get(now_ms, ()):
            lane_api.setMaxSpeed(lane, speed)
