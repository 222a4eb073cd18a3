"""attach: taking a vehicle over from, and handing it back to, a user's script that commands it too
(part of the one door to SUMO, sumo/session.py).

The attack sets a taken-over vehicle's speed mode and speed; the hand back (end of a window, a step
SUMO drives, detach) sets `setSpeed(-1)` and a speed mode. On a simulation someone else started:

  * the speed mode put back is the user's latest: the one the vehicle had when taken over, or one the
    user's script set while the attack had it (a mode that is not the one the attack set last). Before,
    the mode of the first take over was put back, so a `setSpeedMode` of the user's inside a window
    was undone at its end (a vehicle given mode 7 at 70 s drove on under 31 after its 50-120 s window);
  * a speed the user's script set (`setSpeed`, `slowDown`) cannot be read back (TraCI reports no
    commanded speed) and the hand back's `setSpeed(-1)` cancels it. A vehicle driving slower or faster
    than SUMO's own model would (`getSpeedWithoutTraCI`) when the attack takes it over is under such a
    command: one warning names it, the first time;
  * two attachments on one simulation that take over the same vehicle both command it, and the one
    whose step listener runs last wins: one warning names the vehicle, the first time.
Runs the plug-in started itself (the ring, `run --sumocfg`) set mode 31 and speed -1 as before.
"""

from __future__ import annotations

import logging

log = logging.getLogger(__name__)

DEFAULT_SPEED_MODE = 31  # SUMO's default: all safety checks on
SPEED_TOLERANCE_MPS = 1e-6
# (id of the connection, vehicle id) -> the HandOver of the attachment that has the vehicle now
_HELD: dict[tuple[int, str], "HandOver"] = {}


class HandOver:
    def __init__(self, session):
        self._session = session
        self._theirs: dict[str, int] = {}  # attach: the user's speed mode of a vehicle taken over
        self._ours: dict[str, int] = {}  # attach: the speed mode the attack set last, while it has the vehicle
        self._warned: set[str] = set()  # vehicles named in the user-speed warning

    def take_over(self, vehicle_id: str, speed_mode: int) -> None:
        session = self._session
        vehicle = session._api.vehicle
        if session.adopted:
            current = vehicle.getSpeedMode(vehicle_id)
            ours = self._ours.get(vehicle_id)
            if ours is None and not self._shared(vehicle_id):
                self._check_user_speed(vehicle_id)
            if ours is None or current != ours:  # taken over now, or the user's script set a mode since
                self._theirs[vehicle_id] = current
            self._ours[vehicle_id] = speed_mode
        vehicle.setSpeedMode(vehicle_id, speed_mode)

    def release(self, vehicle_id: str) -> None:
        session = self._session
        vehicle = session._api.vehicle
        vehicle.setSpeed(vehicle_id, -1)
        mode = DEFAULT_SPEED_MODE
        if session.adopted:
            self._let_go(vehicle_id)
            ours = self._ours.pop(vehicle_id, None)
            current = vehicle.getSpeedMode(vehicle_id)
            if ours is not None and current != ours:  # the user's script set this one while the attack had it
                self._theirs[vehicle_id] = current
            mode = self._theirs.get(vehicle_id, DEFAULT_SPEED_MODE)
        vehicle.setSpeedMode(vehicle_id, mode)

    def forget(self, vehicle_id: str) -> None:
        self._theirs.pop(vehicle_id, None)
        if self._ours.pop(vehicle_id, None) is not None:
            self._let_go(vehicle_id)

    def _shared(self, vehicle_id: str) -> bool:
        """Register the take over; True (one warning) when another attachment has the vehicle now."""
        key = (id(self._session._api), vehicle_id)
        other = _HELD.get(key)
        _HELD[key] = self
        if other is None or other is self:
            return False
        if vehicle_id not in self._warned:
            self._warned.add(vehicle_id)
            log.warning("sumo_attacks: vehicle %s is taken over at %g s by a second attachment on this simulation while "
                        "another has it: both command its speed, and the one whose step listener runs last wins (said "
                        "once per vehicle; docs/porting.md)", vehicle_id, self._session.time_s)
        return True

    def _let_go(self, vehicle_id: str) -> None:
        key = (id(self._session._api), vehicle_id)
        if _HELD.get(key) is self:
            del _HELD[key]

    def _check_user_speed(self, vehicle_id: str) -> None:
        if vehicle_id in self._warned:
            return
        vehicle = self._session._api.vehicle
        speed, own = vehicle.getSpeed(vehicle_id), vehicle.getSpeedWithoutTraCI(vehicle_id)
        if abs(speed - own) <= SPEED_TOLERANCE_MPS:
            return
        self._warned.add(vehicle_id)
        log.warning("sumo_attacks: vehicle %s drives %.3f m/s where SUMO's own model would drive %.3f m/s when the attack "
                    "takes it over at %g s: a speed your script set (setSpeed, slowDown). The attack commands its speed "
                    "while its window is open, and the hand back's setSpeed(-1) cancels yours (TraCI cannot report it to "
                    "put back): set it again after the window (said once per vehicle; docs/porting.md)",
                    vehicle_id, speed, own, self._session.time_s)
