"""Helpers of the CACC V2V attacks: the leader's message (position, speed, acceleration) at a past instant.

Not an attack (nothing is registered here). A CACC vehicle receives its leader's speed and
acceleration over V2V and derives the gap from the leader's reported position and its own
(trusted) odometer, so a message sent at t_m and used at t gives s~ = s(t_m) - own travel since t_m.
"""

from __future__ import annotations

from sumo_attacks.attacks._v2x import own_travel_m
from sumo_attacks.core.perception import History, Perceived, Perception


def leader_accel_at(history: History, p: Perception) -> float:
    """The leader's acceleration at p.time_s: its speed change since the sample before (0 if none
    or if the leader changed)."""
    before = history.at(p.time_s - 1e-6)
    if before.time_s >= p.time_s or len(before.chain) < 2 or len(p.chain) < 2:
        return 0.0
    if before.chain[1].vehicle_id != p.chain[1].vehicle_id:
        return 0.0
    return (p.chain[1].speed_mps - before.chain[1].speed_mps) / (p.time_s - before.time_s)


def message_of(now: Perception, history: History, sent: Perception) -> Perceived:
    """What the vehicle perceives at now.time_s from the leader's message sent at sent.time_s."""
    gap = sent.gap_m - own_travel_m(history, sent.time_s) if sent.time_s < now.time_s else now.gap_m
    return Perceived(speed_mps=now.speed_mps, gap_m=gap, relative_speed_mps=sent.leader_speed_mps - now.speed_mps,
                     leader_accel_mps2=leader_accel_at(history, sent))
