"""A vehicle inside the junction ahead on a crossing lane, that SUMO's own model stops before the
junction for, harder than it can (part of the one door to SUMO: sumo/path_leaders.py owns one).

TraCI's getLeader does not name a vehicle on a junction lane that crosses the vehicle's way (it asks
SUMO's leader search without junction foes), nor does getJunctionFoes always list it, but SUMO's own
model does follow it: MSVehicle::planMoveInternal asks the exit link of the junction lane ahead for
its link leaders (MSLink::getLeaderInfo), and for a crossing foe whose back is farther from the
crossing point than the vehicle (the two lanes laid over each other at the crossing point: a negative
gap) adaptToJunctionLeader's safe speed is a stop before the junction (or before the crossing point,
or the speed that reaches it once the foe has passed, whichever is higher). When that safe speed
is below what the vehicle can reach at its emergency deceleration, plain SUMO brakes at the
emergency deceleration (MSCFModel::finalizeSpeed) and enters the junction; a commanded vehicle with
safe speed on takes the lower safe speed as it is (MSVehicle::Influencer::influenceSpeed bounds the
deceleration only at its decel, and only with speed mode bit 2), and stops at the lane's end at once.
On a 3x3 two-lane light grid of IDM cars (0.25 s steps, actionStepLength 0.5 s) the commanded truth
did so five times: a car going straight on green at 13.6 m/s stopped in one step (-54 m/s2) for a
car turning left across its way 1.8 m ahead of the junction, where plain SUMO braked at -9 and drove
on (targeted V_avg -2.5 % against plain SUMO).

So in such a step the vehicle is commanded plain SUMO's speed, the emergency deceleration's, with
safe speed off (run/controller.py). The geometry is the lanes' own: the crossing point of the two
junction lanes' shapes, less half the conflict width (the other lane's width over the sine of the
crossing angle). Inside the junction the rule holds only for a foe past its internal junction that
is moving, and only while the vehicle goes on braking at its emergency deceleration: without these
(measured in plain SUMO on that grid) it named 18 steps in which plain SUMO drove on, for a foe
halted just past its internal junction (one that will not pass) or for a vehicle on the junction
with the right of way (MSVehicle::isLeader, whose junction entry times TraCI does not give). Measured
in plain SUMO at every action step on that grid and on its Krauss, EIDM, ACC and mixed variants, the
rule named 13 steps, each at plain SUMO's speed, and no other; a foe at a positive gap, followed at
its follow speed, is not covered (one emergency braking on that grid). With it the commanded truth's
FCD samples below -9 m/s2 went from 5 to 2 (plain SUMO 0; the 2 left have leaders 72 and 174 m ahead),
and the two cars are plain SUMO's through the junction (tests/test_crossing_foes_sumo.py).
"""

from __future__ import annotations

import math

POSITION_EPS_M = 0.1  # [m] SUMO's POSITION_EPS: the stop before the junction is this far short of the lane's end
HALTING_SPEED_MPS = 0.1  # [m/s] SUMO_const_haltingSpeed
MIN_SINE = 0.2  # the sine of the crossing angle is taken at least this (as SUMO's conflict width)
EMERGENCY_TOLERANCE_MPS2 = 0.05  # [m/s2] an acceleration this close to minus the emergency deceleration is that braking


def _crossing(a: list, b: list) -> tuple[float, float, float, float, float] | None:
    """(distance along a, along b, sine of the angle, a's shape length, b's) of the last crossing of
    two polylines along a, or None when they do not cross."""
    def arcs(shape):
        out = [0.0]
        for (x0, y0), (x1, y1) in zip(shape, shape[1:]):
            out.append(out[-1] + math.hypot(x1 - x0, y1 - y0))
        return out
    along_a, along_b = arcs(a), arcs(b)
    best = None
    for i in range(len(a) - 1):
        (x1, y1), (x2, y2) = a[i], a[i + 1]
        for j in range(len(b) - 1):
            (x3, y3), (x4, y4) = b[j], b[j + 1]
            d = (x2 - x1) * (y4 - y3) - (y2 - y1) * (x4 - x3)
            if abs(d) < 1e-12:
                continue  # parallel
            t = ((x3 - x1) * (y4 - y3) - (y3 - y1) * (x4 - x3)) / d
            u = ((x3 - x1) * (y2 - y1) - (y3 - y1) * (x2 - x1)) / d
            if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
                la, lb = math.hypot(x2 - x1, y2 - y1), math.hypot(x4 - x3, y4 - y3)
                here = (along_a[i] + t * la, along_b[j] + u * lb, abs(d) / (la * lb), along_a[-1], along_b[-1])
                if best is None or here[0] > best[0]:
                    best = here
    return best


class CrossingFoes:
    """The emergency-braking rule of one session (composition: its PathLeaders owns one)."""

    def __init__(self, session):
        self._session = session
        self._foes: dict[tuple, tuple] = {}  # (junction lane, inside) -> its crossing foe lanes with their geometry (static)
        self._after: frozenset | None = None  # the junction lanes after an internal junction (static)

    def _after_internal_junction(self) -> frozenset:
        """The junction lanes that follow an internal junction (static: read once)."""
        if self._after is None:
            lane = self._session._api.lane
            self._after = frozenset(link[4] for internal in lane.getIDList() if internal.startswith(":")
                                    for link in lane.getLinks(internal) if link[4])
        return self._after

    def _crossing_lanes(self, via: str, inside: bool = False) -> tuple:
        """(foe lane, distance along `via` to the conflict, along the foe lane, the foe's conflict width)
        of the junction lanes that cross `via` and lead out of the junction (static: read once)."""
        got = self._foes.get((via, inside))
        if got is None:
            lane = self._session._api.lane
            links = lane.getLinks(via)
            exit_lane = links[0][0] if links else ""
            shape, start = lane.getShape(via), lane.getShape(via)[0]
            found = []
            for foe in lane.getInternalFoes(via):
                foe_links = lane.getLinks(foe)
                foe_shape = lane.getShape(foe)
                if (not foe_links or foe_links[0][4] or foe_links[0][0] == exit_lane  # a continuation lane, the same target
                        or math.hypot(foe_shape[0][0] - start[0], foe_shape[0][1] - start[1]) < POSITION_EPS_M):  # the same source
                    continue
                if inside and foe not in self._after_internal_junction():
                    continue  # inside the junction only a foe past its internal junction (it was let through there)
                cross = _crossing(shape, foe_shape)
                if cross is None:
                    continue
                s_via, s_foe, sine, len_via, len_foe = cross
                sine = max(sine, MIN_SINE)
                s_via *= lane.getLength(via) / len_via if len_via > 0 else 1.0
                s_foe *= lane.getLength(foe) / len_foe if len_foe > 0 else 1.0
                own_width, foe_width = lane.getWidth(via) / sine, lane.getWidth(foe) / sine
                found.append((foe, s_via - foe_width / 2.0, s_foe - own_width / 2.0, foe_width, own_width))
            got = self._foes[(via, inside)] = tuple(found)
        return got

    def emergency_speed(self, vehicle_id: str, to_end_m: float, via: str, speed_mps: float,
                        dt_s: float) -> float | None:
        """The speed of plain SUMO's emergency braking in this step when a vehicle on a junction lane
        crossing `via` (the junction lane the vehicle is on or enters, `to_end_m` ahead: negative, less
        its position on it, when on it) makes SUMO's safe speed lower than that (None otherwise, or when
        the vehicle can still stop before the junction)."""
        v = self._session._api.vehicle
        emergency = v.getEmergencyDecel(vehicle_id)
        floor = speed_mps - emergency * dt_s
        if floor <= 0.0 or to_end_m - POSITION_EPS_M > speed_mps * speed_mps / (2.0 * emergency) + 2.0 * speed_mps * dt_s:
            return None  # it stops in this step anyway, or it can still stop before the junction
        inside = to_end_m <= 0.0
        if inside and v.getAcceleration(vehicle_id) > -emergency + EMERGENCY_TOLERANCE_MPS2:
            return None  # inside the junction only while it goes on braking at its emergency deceleration (measured)
        foes = self._crossing_lanes(via, inside)
        if not foes:
            return None
        min_gap = self._session._static(vehicle_id)[0]
        stop_at_end = None
        for foe_lane, to_conflict, foe_to_conflict, width, foe_width in foes:
            dist_m = to_end_m + to_conflict  # to the crossing point
            if dist_m + width < 0.0:
                continue  # behind the crossing point
            for other in self._session._api.lane.getLastStepVehicleIDs(foe_lane):
                other_speed = v.getSpeed(other)
                if other_speed < HALTING_SPEED_MPS and inside:
                    continue  # halted (waiting at its internal junction, its front just past it): one that will not pass (measured)
                length = self._session._static(other)[1]
                back_dist = foe_to_conflict - (v.getLanePosition(other) - length)
                if back_dist + foe_width < 0.0:
                    continue  # past the crossing point
                if dist_m < -POSITION_EPS_M and not (dist_m > 0.0 and back_dist < length):
                    continue  # in the conflict area already, the foe not in the way
                gap = dist_m - min_gap - back_dist - foe_width
                if gap >= 0.0:
                    continue  # followed at its follow speed (not covered: see the module's docstring)
                if stop_at_end is None:
                    stop_at_end = v.getStopSpeed(vehicle_id, speed_mps, to_end_m - POSITION_EPS_M)
                if stop_at_end >= floor:
                    return None
                safe = stop_at_end
                if dist_m >= 0.0:  # the speed that reaches the crossing point once the foe has passed it, at most the stop there
                    stop_there = v.getStopSpeed(vehicle_id, speed_mps, dist_m - min_gap)
                    past_s = (dist_m - gap) / max(other_speed, HALTING_SPEED_MPS)
                    final = max(speed_mps, 2.0 * (dist_m - min_gap) / past_s - speed_mps)
                    safe = max(safe, min(speed_mps + (final - speed_mps) / past_s * dt_s, stop_there))
                if safe < floor:
                    return floor
        return None
