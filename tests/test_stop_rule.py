"""Where a taken-over vehicle will stop and how it brakes for it (sumo/stop_rules.py, the next-stop
rule of the junction rules), on a fake TraCI: no SUMO. tests/test_stops_sumo.py checks it in SUMO."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from sumo_attacks.core.approach import free_speed_mps
from sumo_attacks.sumo.own_model import OwnModel
from sumo_attacks.sumo.stop_rules import BUS_STOP, CHARGING_STATION, STOP_END_EPS_M

PARKING_AREA = 64
MIN_GAP_M = 2.5


def _stop(lane="E_0", end_m=100.0, flags=0, place="", speed=0.0, start_m=None, until=-1.0):
    return SimpleNamespace(lane=lane, startPos=end_m if start_m is None else start_m, endPos=end_m, stopFlags=flags,
                           stoppingPlaceID=place, speed=speed, until=until)


class _Vehicle:
    def __init__(self, stops, stopped=False, positions=None, lengths=None, driving_m=None):
        self.stops, self.stopped = stops, stopped
        self.positions, self.lengths = positions or {}, lengths or {}
        self.driving_m = driving_m
        self.asked: list[float] = []  # the gaps getStopSpeed was asked for

    def getStops(self, vid, limit):
        return self.stops[:limit]

    def getStopState(self, vid):
        return 1 if self.stopped else 0

    def getLanePosition(self, vid):
        return self.positions[vid]

    def getLength(self, vid):
        return self.lengths[vid]

    def getDrivingDistance(self, vid, edge, pos, lane_index):
        return self.driving_m

    def getStopSpeed(self, vid, speed, gap):
        self.asked.append(gap)
        return max(0.0, gap / 10.0)  # any speed that grows with the gap

    def getDecel(self, vid):
        return 4.5


def _model(vehicle, at_bus_stop=(), at_charging_station=(), now_s=0.0):
    place = SimpleNamespace(getVehicleIDs=lambda sid: list(at_bus_stop))
    charger = SimpleNamespace(getVehicleIDs=lambda sid: list(at_charging_station))
    api = SimpleNamespace(vehicle=vehicle, busstop=place, chargingstation=charger,
                          simulation=SimpleNamespace(getTime=lambda: now_s, getOption=lambda name: "false" if "ballistic" in name else "0"),
                          vehicletype=SimpleNamespace(getIDCount=lambda: 0, getIDList=lambda: ()),  # the Euler update
                          lane=SimpleNamespace(getLength=lambda lane: 1000.0))
    session = SimpleNamespace(_api=api, raw=None, _static=lambda vid: (MIN_GAP_M, 5.0))  # raw: no libsumo module
    return OwnModel(session)


def test_a_stop_on_this_edge_is_braked_for_to_its_end():
    vehicle = _Vehicle([_stop(lane="E_1", end_m=100.0)])  # another lane of the same edge: SUMO brakes all the same
    limit = _model(vehicle).stops.next_stop_limit("v", 10.0, 0.5, "E_0", 60.0, beyond_allowed=True)
    assert vehicle.asked == [pytest.approx(40.0 + STOP_END_EPS_M)]
    assert limit == pytest.approx(10.0 - 4.5 * 0.5)  # its stop speed (4.0) is harder than decel: decel only


def test_no_stop_or_already_stopped_asks_nothing():
    for vehicle in (_Vehicle([]), _Vehicle([_stop()], stopped=True)):
        assert _model(vehicle).stops.next_stop_limit("v", 10.0, 0.5, "E_0", 60.0, beyond_allowed=False) is None
        assert vehicle.asked == []


def test_a_waypoint_is_its_speed_over_its_range_and_the_approach_speed_before_it():
    waypoint = _stop(start_m=80.0, end_m=120.0, speed=5.0)
    limit = lambda vehicle, pos_m, speed_mps=10.0, lane="E_0": _model(vehicle).stops.next_stop_limit(  # noqa: E731
        "v", speed_mps, 0.5, lane, pos_m, beyond_allowed=True)
    assert limit(_Vehicle([waypoint]), 90.0) == 5.0 and limit(_Vehicle([waypoint]), 80.0) == 5.0  # in its range
    assert limit(_Vehicle([waypoint]), 121.0) is None  # beyond it (SUMO then drops the stop)
    assert limit(_Vehicle([waypoint]), 120.0) is None  # at its end (SUMO's keepStopping ends there)
    # 20 m before: SUMO's free speed to 5 m/s at startPos, no harder than decel; no stop speed asked
    vehicle = _Vehicle([waypoint])
    assert limit(vehicle, 60.0, speed_mps=5.0) == pytest.approx(free_speed_mps(5.0, 4.5, 20.0, 5.0, 0.5))
    assert limit(vehicle, 60.0, speed_mps=20.0) == pytest.approx(20.0 - 4.5 * 0.5)  # too fast: decel only
    assert 5.0 < free_speed_mps(5.0, 4.5, 20.0, 5.0, 0.5) < 20.0 - 4.5 * 0.5 and vehicle.asked == []
    # on a later edge: the driving distance to startPos, even where stopping short of the lane end allows
    # the command (the gate does not bound a free speed)
    later = _Vehicle([_stop(lane="F_0", start_m=10.0, end_m=50.0, speed=5.0)], driving_m=30.0)
    assert limit(later, 60.0, speed_mps=5.0) == pytest.approx(free_speed_mps(5.0, 4.5, 30.0, 5.0, 0.5))
    assert limit(_Vehicle([_stop(lane="F_0", speed=5.0)], driving_m=-1073741824.0), 60.0) is None  # not ahead


def test_a_stop_beyond_this_lane_is_asked_only_when_it_can_bind():
    vehicle = _Vehicle([_stop(lane="F_0", end_m=30.0)], driving_m=130.0)
    assert _model(vehicle).stops.next_stop_limit("v", 10.0, 0.5, "E_0", 60.0, beyond_allowed=True) is None  # the gate
    limit = _model(vehicle).stops.next_stop_limit("v", 10.0, 0.5, "E_0", 60.0, beyond_allowed=False)
    assert vehicle.asked == [pytest.approx(130.0 + STOP_END_EPS_M)] and limit == pytest.approx(13.0 + STOP_END_EPS_M / 10)
    # behind the vehicle on this edge (a looped route): the distance along the route, not a negative one
    behind = _Vehicle([_stop(lane="E_0", end_m=30.0)], driving_m=430.0)
    _model(behind).stops.next_stop_limit("v", 10.0, 0.5, "E_0", 60.0, beyond_allowed=False)
    assert behind.asked == [pytest.approx(430.0 + STOP_END_EPS_M)]
    # not on the route ahead: SUMO's invalid distance
    lost = _Vehicle([_stop(lane="F_0")], driving_m=-1073741824.0)
    assert _model(lost).stops.next_stop_limit("v", 10.0, 0.5, "E_0", 60.0, beyond_allowed=False) is None


@pytest.mark.parametrize("flags, where", [(BUS_STOP, "bus"), (CHARGING_STATION, "charger")])
def test_at_a_stopping_place_it_queues_a_min_gap_behind_the_last_vehicle_there(flags, where):
    stop = _stop(end_m=100.0, flags=flags, place="s")
    others = {"a": 100.0, "b": 92.0}  # their fronts; both 5 m long
    vehicle = _Vehicle([stop], positions=others, lengths={"a": 5.0, "b": 5.0})
    model = _model(vehicle, **({"at_bus_stop": others} if where == "bus" else {"at_charging_station": others}))
    assert model.stops.stop_end_m("v", stop) == pytest.approx(92.0 - 5.0 - MIN_GAP_M - STOP_END_EPS_M)
    model.stops.next_stop_limit("v", 10.0, 0.5, "E_0", 40.0, beyond_allowed=True)
    assert vehicle.asked == [pytest.approx(92.0 - 5.0 - MIN_GAP_M - 40.0)]
    # an empty stopping place, or a parking area (SUMO picks a lot), ends where the stop does
    assert _model(_Vehicle([stop])).stops.stop_end_m("v", stop) == 100.0
    parking = _stop(end_m=100.0, flags=PARKING_AREA | 1, place="p")
    assert _model(vehicle, at_bus_stop=others).stops.stop_end_m("v", parking) == 100.0


def test_past_the_free_place_it_brakes_to_a_standstill_at_once():
    stop = _stop(end_m=100.0, flags=BUS_STOP, place="s")
    vehicle = _Vehicle([stop], positions={"a": 100.0}, lengths={"a": 5.0})
    _model(vehicle, at_bus_stop=("a",)).stops.next_stop_limit("v", 2.0, 0.5, "E_0", 95.0, beyond_allowed=True)
    assert vehicle.asked == [0.0]


def test_a_waypoint_reached_before_its_until_is_stopped_at_its_end():
    early = _stop(start_m=80.0, end_m=120.0, speed=5.0, until=60.0)
    limit = lambda vehicle, pos_m, now_s, speed_mps=5.0: _model(vehicle, now_s=now_s).stops.next_stop_limit(  # noqa: E731
        "v", speed_mps, 0.5, "E_0", pos_m, beyond_allowed=True)
    # in its range 20 m before the end: 4 s at 5 m/s, so until 60 s is early from t < 56 s: the stop speed to the end
    vehicle = _Vehicle([early])
    assert limit(vehicle, 100.0, now_s=50.0) == pytest.approx(5.0 - 4.5 * 0.5)  # its stop speed (2.0), no harder than decel
    assert vehicle.asked == [pytest.approx(20.0 + STOP_END_EPS_M)]
    assert limit(_Vehicle([early]), 100.0, now_s=50.0, speed_mps=2.5) == pytest.approx(2.0001)
    assert limit(_Vehicle([early]), 100.0, now_s=56.0) == 5.0  # not early: the waypoint's speed
    # held at its end until then, released after
    assert limit(_Vehicle([early]), 120.0, now_s=58.0, speed_mps=0.0) == pytest.approx(STOP_END_EPS_M / 10.0)
    assert limit(_Vehicle([early]), 120.0, now_s=60.0, speed_mps=0.0) is None
    # before the range, 20 m short of it at 8 m/s: 3.1 s there and 8 s through it
    vehicle = _Vehicle([early])
    assert limit(vehicle, 60.0, now_s=40.0, speed_mps=8.0) == pytest.approx(6.0)  # the stop speed to its end, 60 m ahead
    assert vehicle.asked == [pytest.approx(60.0)]
    late = limit(_Vehicle([early]), 60.0, now_s=49.0, speed_mps=8.0)
    assert late == pytest.approx(max(free_speed_mps(8.0, 4.5, 20.0, 5.0, 0.5), 8.0 - 4.5 * 0.5)) and late != pytest.approx(6.0)
