"""The part of a SumoSession every controller test without SUMO fakes: one car, "0", that appears
in the first step and never leaves (run/controller.py asks for departures and arrivals each step)."""

from __future__ import annotations


class _NoCrossingFoes:
    """sumo/path_leaders.py's question the controller asks each acting step: no crossing foe here."""

    def emergency_speed(self, vid, speed_mps, dt_s):
        return None


class OneCarSession:
    """departed_ids gives ("0",) once; nothing ever arrives; forgetting a vehicle changes nothing;
    no foe crosses its way."""

    path_leaders = _NoCrossingFoes()

    def __init__(self, time_s: float, step_length_s: float):
        self.time_s, self.step_length_s = time_s, step_length_s
        self._first = True
        self.parked_s: tuple[float, ...] = ()  # the steps the car stands parked off the road in

    def off_road(self, vid):
        return self.time_s in self.parked_s

    def on_opposite(self, vid):
        return False

    def departed_ids(self):
        first, self._first = self._first, False
        return ("0",) if first else ()

    def arrived_ids(self):
        return ()

    def forget(self, vid):
        pass
