"""The speed SUMO's lane-change model asks of a commanded vehicle, read back one step late.

SUMO applies the lane changer's speed requests inside the vehicle's own speed update
(`MSCFModel::finalizeSpeed` calls the model's `patchSpeed`: braking to let a merging vehicle in,
slowing down to a gap it wants to change into, stopping short of where a blocked change must
happen), and `MSVehicle::processTraCISpeedControl` then replaces that speed by the TraCI command,
keeping it as the influencer's original speed (`vehicle.getSpeedWithoutTraCI`). So a commanded step
loses the request, and the request of the step just driven is known only after it. The requests
are set by the lane changer of the step before and mostly last several steps: where the speed SUMO's
own model would have driven in the step just commanded was lower than both what the vehicle drove
and the lowest speed its own model plans for its true input (its dawdling's floor), that speed caps
the next command, braking no harder than the vehicle's decel. Only for Krauss's models (SUMO's
default; KraussPS, KraussOrig1) and IDM, whose speed under a command SUMO plans from the command
(`MSVehicle::planMoveInternal`) as the command capped by its own limits: an IDM car replayed its
plain-SUMO trajectory by setSpeed had getSpeedWithoutTraCI equal to the command in every step, and
the read-back left IDM's single-lane runs under six attacks byte for byte as they were (an earlier
note here said IDM took the command as its desired speed; not so measured on SUMO 1.28). Not for
the models that keep state between steps (IDMM, ACC, CACC, W99, Wiedemann, EIDM, ...), whose own
speed for the true input the plug-in does not know (sumo/own_model.py STATELESS_MODELS). Only
slowdowns are read back: SUMO's speed-ups of a blocked change only halve the dawdling, which the
command cannot tell from SUMO's own dawdling. An IDM vehicle's request is read as lying half-way
between the same speed and the same acceleration from the speed the command has just set (the lane
changer makes it from that state), and the capped command goes a hair (REQUEST_PROBE_MPS) above it:
SUMO plans the step from the command, so a request at or below the command would not show in its
own speed, and one that lasts went unseen every other step (docs/porting.md, "Lane changing": a
motorway with ramps -2.13 % before, -0.47 % after, over ten seeds). Measured (docs/porting.md, `truth --command-truth`
against plain SUMO, three seeds): on a sublane motorway with ramps (0.2 s steps) -7.7 % without
this, -2.7 % with it; on a two-lane road that drops to one lane -11.6 %, now 0.0 %; with IDM cars
on that road -9.83, -7.04, -10.15 % (seeds 7, 1, 2), now +0.18, +0.22, +0.16 %.
"""

from __future__ import annotations

from sumo_attacks.core.dawdle import DAWDLING_MODELS

#: the models whose original speed under a command is the command as SUMO capped it, with the lane changer's requests
READ_BACK_MODELS = DAWDLING_MODELS | {"IDM"}
SPEED_TOLERANCE_MPS = 1e-3  # [m/s] SUMO's own speed this much below the vehicle's is a lane-change request (it zeroes a creep)
CLOCK_TOLERANCE_S = 1e-6  # [s] SUMO's clock ticks in whole milliseconds
# [m/s] an IDM vehicle's capped command this far above the request it follows: SUMO plans the step from the command,
# so a request at or below the command stays visible in the next step's original speed (the cap then holds on)
REQUEST_PROBE_MPS = 2.0 * SPEED_TOLERANCE_MPS


class LaneChangeRequests:
    """The lane changer's speed request of a commanded vehicle (composition: sumo/own_model.py owns one)."""

    def __init__(self, session, decel, dawdle, model):
        self._session = session
        self._decel = decel  # (vehicle id) -> its vType's decel
        self._dawdle = dawdle  # OwnModel.dawdle (sumo/dawdling.py)
        self._model = model  # (vehicle id) -> its vType's carFollowModel, None when unknown
        self._read_back: dict[str, str] = {}  # vehicle id -> its model if it is read back (READ_BACK_MODELS), else ""; read once
        self._last: dict[str, tuple[float, float, float]] = {}  # vehicle id -> (time, speed, speed planned and commanded)

    def forget(self, vehicle_id: str) -> None:
        self._last.pop(vehicle_id, None)
        self._read_back.pop(vehicle_id, None)

    def cap(self, vehicle_id: str, speed_mps: float, planned_mps: float, command_mps: float, dt_s: float) -> float | None:
        """The cap on this step's command (None: no request) of a Krauss or IDM vehicle at speed_mps, about to be
        commanded command_mps (dawdled, as sent), whose own model plans planned_mps for its true input (not
        dawdled). Asks SUMO only when the step before was one of these too (one getSpeedWithoutTraCI)."""
        read_back = self._read_back.get(vehicle_id)
        if read_back is None:
            model = self._model(vehicle_id)
            read_back = self._read_back[vehicle_id] = model if model in READ_BACK_MODELS else ""
        if not read_back:
            return None
        now_s = self._session.time_s
        last = self._last.get(vehicle_id)
        cap = None
        if last is not None and abs(now_s - dt_s - last[0]) <= CLOCK_TOLERANCE_S:
            original = self._requested(vehicle_id, last, speed_mps, dt_s)
            if original is not None:
                idm = read_back == "IDM"
                if idm:
                    # the request SUMO's lane changer makes from this step's state, read from the one it made from
                    # the step before's: between the same speed and the same acceleration from the speed now
                    original += 0.5 * (speed_mps - last[1])
                cap = max(original, speed_mps - self._decel(vehicle_id) * dt_s, 0.0)
                if idm:
                    cap += REQUEST_PROBE_MPS
        driven = min(planned_mps, command_mps) if cap is None else min(planned_mps, command_mps, cap)
        self._last[vehicle_id] = (now_s, speed_mps, driven)
        return cap

    def held_cap(self, vehicle_id: str, speed_mps: float, dt_s: float) -> float | None:
        """Between a vehicle's action points (its vType's actionStepLength longer than the step) SUMO keeps
        the acceleration it planned at the last one, the lane changer's request included, and plans nothing
        new, so the original speed is the planned one only in the step after an action point. Then: the
        speed at that point's acceleration with its request (speed_mps plus what SUMO's own speed gained
        from where the action point started), braking no harder than decel; None without a request."""
        if not self._read_back.get(vehicle_id):
            return None
        last = self._last.get(vehicle_id)
        if last is None or abs(self._session.time_s - dt_s - last[0]) > CLOCK_TOLERANCE_S:
            return None
        original = self._requested(vehicle_id, last, speed_mps, dt_s)
        if original is None:
            return None
        return max(speed_mps + original - last[1], speed_mps - self._decel(vehicle_id) * dt_s, 0.0)

    def _requested(self, vehicle_id: str, last: tuple[float, float, float], speed_mps: float, dt_s: float) -> float | None:
        """SUMO's own speed of the step just driven (the influencer's original speed) when it is a request: below
        the lowest speed the vehicle's own model gives for what it was commanded (its dawdling's floor), else None.
        SUMO planned that step from the command and the vehicle's own limits (the speed it drove;
        MSVehicle::planMoveInternal), dawdled it and then applied the lane changer's requests."""
        lowest = self._dawdle(vehicle_id, last[1], min(last[2], speed_mps), dt_s, 1.0)
        original = self._session._api.vehicle.getSpeedWithoutTraCI(vehicle_id)
        return original if original < lowest - SPEED_TOLERANCE_MPS else None
