"""Helpers of the V2X message-falsification attacks: the leader's message, seeded noise, own travel.

Not an attack (nothing is registered here). A V2X message from the leader carries its position
and speed; the ACC derives the gap as the leader's reported position minus its own (on-board,
trusted) position, so falsifying or holding the position shifts the perceived gap, and the
perceived relative speed is the reported leader speed minus the own speed.
"""

from __future__ import annotations

import hashlib
import math

from sumo_attacks.core.perception import History, Perceived, Perception

#: how far back the message attacks that integrate the own travel since onset keep perceptions
MESSAGE_MEMORY_S = 600.0  # [s] longer than any attack window of the bundled scenarios


def unit_uniform(seed: int, vehicle_id: str, time_s: float, salt: str) -> float:
    """A number in [0, 1) fixed by (seed, vehicle, instant, salt): same inputs, same number.

    The instant is taken in SUMO's whole milliseconds, so the draw does not depend on the order
    in which vehicles or runs are evaluated (the attack keeps no per-vehicle state).
    """
    key = f"{seed}|{vehicle_id}|{round(time_s * 1000.0)}|{salt}".encode()
    digest = hashlib.blake2b(key, digest_size=8).digest()
    return int.from_bytes(digest, "big") / 2.0**64


def standard_normal(seed: int, vehicle_id: str, time_s: float, salt: str) -> float:
    """A seeded N(0, 1) draw (Box-Muller on two unit_uniform draws)."""
    u1 = unit_uniform(seed, vehicle_id, time_s, salt + ":1")
    u2 = unit_uniform(seed, vehicle_id, time_s, salt + ":2")
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)


def own_travel_m(history: History, since_s: float) -> float:
    """Distance the vehicle drove after `since_s` up to its latest perception.

    SUMO moves a vehicle by x(t + dt) = x(t) + v(t + dt) dt (Euler), so each recorded sample
    contributes its own speed times the time since the sample before it.
    """
    total = 0.0
    previous = since_s
    for p in history.since(since_s):
        total += p.speed_mps * (p.time_s - previous)
        previous = p.time_s
    return total


def received(now: Perception, gap_m: float, leader_speed_mps: float) -> Perceived:
    """The IDM input when the leader's message says (gap, speed) and the own speed is true."""
    return Perceived(speed_mps=now.speed_mps, gap_m=gap_m, relative_speed_mps=leader_speed_mps - now.speed_mps)


FALSIFY = ("position", "speed", "both")


def falsifies_position(falsify: str) -> bool:
    return falsify in ("position", "both")


def falsifies_speed(falsify: str) -> bool:
    return falsify in ("speed", "both")
