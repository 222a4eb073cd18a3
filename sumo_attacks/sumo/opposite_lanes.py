"""Overtaking on the opposite-direction lane (a net built with `netconvert --opposites.guess`, or
`<neigh>` lanes of its own; vTypes with lcOpposite > 0).

While a vehicle overtakes on the opposite lane, TraCI reports it on that lane, at that lane's
position, and its `getLeader` is that lane's own-direction leader: a vehicle coming the other way
that it has already passed (measured on SUMO 1.28: an overtaking car 10 m ahead of an oncoming
truck it had just passed, moving apart at 30 m/s, got that truck as its leader, and getFollowSpeed
for it braked the car 2.45 m/s^2 where plain SUMO accelerated it freely). SUMO's own model there
follows the overtaken vehicle and the oncoming ones, which TraCI does not report; so while a
target is on the opposite side, SUMO drives it (run/controller.py, as a parked vehicle) and the
attack does not act in those steps (a warning says so: run/engine.py).

A vehicle is on the opposite side when its lane's edge (for an internal lane: the edge of the lane
after it) is not the edge of its route it is on (after an internal lane: the next one). The net
file is scanned as bytes for `<neigh lane="...">` (no XML parser, as sumo/junction_types.py does);
a network without one is never asked about.
"""

from __future__ import annotations

import gzip
import re
from functools import lru_cache
from pathlib import Path

_NEIGH = re.compile(rb'<neigh\s[^>]*\blane\s*=\s*"([^"]*)"')


@lru_cache(maxsize=8)
def opposite_lanes(net_file: str) -> frozenset[str]:
    """The ids of the lanes this net file names as some lane's opposite (empty when it cannot be read)."""
    try:
        raw = Path(net_file).read_bytes()
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
    except (OSError, EOFError, gzip.BadGzipFile):
        return frozenset()
    return frozenset(m.group(1).decode("utf-8", "replace") for m in _NEIGH.finditer(raw))


def _edge(lane_id: str) -> str:
    return lane_id.rsplit("_", 1)[0]


class OppositeDriving:
    """Which of a session's vehicles drive on the opposite lane (one per session)."""

    def __init__(self, session):
        self._session = session
        self._edges: frozenset[str] | None = None  # the edges with a lane that is some lane's opposite (read once)

    def edges(self) -> frozenset[str]:
        if self._edges is None:
            try:
                net_file = self._session.option("net-file")
            except Exception:  # noqa: BLE001 - a connection without the option: no opposite lane is known
                net_file = ""
            self._edges = frozenset(_edge(lane) for lane in opposite_lanes(net_file)) if net_file else frozenset()
        return self._edges

    def on_opposite(self, vehicle_id: str) -> bool:
        """Whether the vehicle drives on an opposite-direction lane, overtaking."""
        edges = self._edges if self._edges is not None else self.edges()
        if not edges:
            return False
        session = self._session
        lane = session.lane_id(vehicle_id)
        if not lane:
            return False
        internal = lane[0] == ":"
        if internal:
            after = session.own_model.lane_after(lane)
            if not after or after[0] == ":":
                return False
            edge = _edge(after)
        else:
            edge = _edge(lane)
        if internal and _edge(lane) not in edges or not internal and edge not in edges:
            return False
        api = session._api.vehicle
        route, index = api.getRoute(vehicle_id), api.getRouteIndex(vehicle_id) + (1 if internal else 0)
        return not (0 <= index < len(route) and route[index] == edge)
