"""The speed SUMO plans a vehicle's approach to its next link from (part of sumo/own_model.py).

MSVehicle::planMoveInternal walks the vehicle's lanes ahead. It adapts the speed to the leaders on its
own lane, then registers the approach to the next link (the arrival time and speed that the link's
right of way is judged by, for the vehicle and for its foes) from the speed it has so far, and only then
adapts to what lies beyond the link: the leader on a lane past it, the next lane's lower limit (a
turn's internal lane). A commanded vehicle's approach is registered from the command instead (SUMO
caps the planned speed at it), which is its final speed, after everything beyond the link. At a
roundabout's entry an IDM car commanded its own final speed (6.53 m/s, the internal lane's limit) was
refused the link where plain SUMO's car, planning from about 7.5 m/s, drove on (measured in plain libsumo:
a command of 7.0 under safe speed gave plain SUMO's 6.53, one of 6.6 gave 4.86).

So where SUMO's own safe speed decides the step (a junction foe or a yielding link ahead, safe speed
on, a model whose safe speed getFollowSpeed gives), a command that the corruption leaves at the
truth's speed or above is raised to this planning speed: SUMO's safe speed then brings the vehicle down
to its own final speed, from the same link decisions as in plain SUMO (run/controller.py). That is the
commanded truth's path (--command-truth); in an attack run such a step is not commanded at all, SUMO
drives it (docs/porting.md).
"""

from __future__ import annotations

import math


def planning_speed_mps(session, vehicle_id: str, speed_mps: float, chain, dt_s: float, accel_mps2: float,
                       allowed_mps: float) -> float:
    """The speed SUMO plans the vehicle's next link from: its own model's speed for its true leader when
    that one is on its own lane, else its next speed's upper bound, v + accel dt at most its allowed
    speed allowed_mps (chain: its true leader chain, chain[0] itself). Not IDM's free-road speed on that
    lane: at a generated roundabout's entry on SUMO 1.26 a command of that (7.77 m/s) was refused the
    link where v + accel dt (7.83) and plain SUMO went on (tests/test_link_planning_sumo.py runs on 1.26
    and 1.28)."""
    lane = session.lane_and_position(vehicle_id)[0]
    if len(chain) > 1 and math.isfinite(chain[0].gap_m) and session.lane_and_position(chain[1].vehicle_id)[0] == lane:
        leader = chain[1]
        return session.follow_speed(vehicle_id, speed_mps, chain[0].gap_m, leader.speed_mps, leader.vehicle_id, dt_s)
    return min(speed_mps + accel_mps2 * dt_s, allowed_mps)
