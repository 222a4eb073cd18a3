"""Steps where the attack passes the truth are SUMO's own (run/controller.py, follow model "own"):
the vehicle is not commanded in them, a vehicle commanded before is handed back, and the observers
still see what it received. `hand_back_truth=False` (--command-truth) commands every step. No SUMO.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from controller_fakes import OneCarSession
from sumo_attacks.attacks.base import Attack
from sumo_attacks.core.perception import History, Perceived, Perception, VehicleState
from sumo_attacks.core.schedule import Schedule
from sumo_attacks.run.controller import AttackController

DT_S = 0.5
BASE_MODE = 24


@dataclass(frozen=True)
class _Sometimes(Attack):
    """The truth, but the gap doubled in the steps listed (by time) and, with `forced`, a held speed."""

    name = "sometimes"
    corrupted_s: tuple[float, ...] = ()
    forced_s: tuple[float, ...] = ()
    dv_s: tuple[float, ...] = ()  # steps where only the relative speed is off

    def perceive(self, now: Perception, history: History, onset: Perception) -> Perceived:
        truth = Perceived.truth(now)
        if now.time_s in self.forced_s:
            return Perceived(truth.speed_mps, truth.gap_m, truth.relative_speed_mps, forced_speed_mps=3.0)
        if now.time_s in self.dv_s:
            return Perceived(truth.speed_mps, truth.gap_m, truth.relative_speed_mps + 1e-12)
        if now.time_s in self.corrupted_s:
            return Perceived(truth.speed_mps, 2.0 * truth.gap_m, truth.relative_speed_mps)
        return truth


class _Session(OneCarSession):
    """One car behind one leader; records every call that changes SUMO."""

    def __init__(self):
        super().__init__(0.0, DT_S)
        self.calls: list[tuple] = []
        self.tracked: list[float] = []  # the steps its junction approach was followed in
        self.gap_m = 20.0  # to the leader: its follow speed binds below 80 m, 40 m once doubled

    def perceive(self, vid, vehicles_ahead, lookahead_m):
        return Perception(self.time_s, (VehicleState("0", 10.0, self.gap_m, 5.0), VehicleState("1", 8.0, math.inf, 5.0)))

    def follow_speed(self, vid, speed, gap, leader_speed, leader_id, dt):
        return min(speed + 2.6 * dt, leader_speed + 0.1 * gap)

    def own_safe_speed_matches(self, vid):
        return True

    def junction_limit(self, vid, speed, dt, commanded_mps=None):
        return None, False

    def held_speed(self, vid, time_s, speed, dt):
        return None

    def dawdle(self, vid, speed, planned, dt):
        return planned

    def lane_change_cap(self, vid, speed, planned, command, dt):
        return None  # no lane changer here

    def take_over(self, vid, mode):
        self.calls.append((self.time_s, "mode", mode))

    def command_speed(self, vid, speed):
        self.calls.append((self.time_s, "speed", round(speed, 9)))

    def release(self, vid):
        self.calls.append((self.time_s, "release"))

    def release_if_present(self, vid):
        self.release(vid)
        return True

    def track_approach(self, vid):
        self.tracked.append(self.time_s)


def _drive(attack: Attack, steps: int, parked_s: tuple[float, ...] = (), gap_m: dict[float, float] | None = None,
           **controller_args):
    session = _Session()
    session.parked_s = parked_s
    seen = []
    controller = AttackController(attack=attack, targets=("0",), schedule=Schedule.single(0.0, (steps - 1) * DT_S + 0.1),
                                  idm_for=lambda vid: pytest.fail("the IDM law is not used here"), speed_mode=BASE_MODE,
                                  follow_model="own", **controller_args)
    controller.add_command_hook(lambda vid, truth, received, accel: seen.append((truth.time_s, received.gap_m, accel)))
    for k in range(steps + 2):  # two steps after the window: handed back at its end
        session.time_s = k * DT_S
        session.gap_m = (gap_m or {}).get(session.time_s, 20.0)
        controller.after_step(session)
    return session, controller, seen


def test_the_truth_is_never_commanded():
    session, controller, seen = _drive(_Sometimes(), 6)
    assert session.calls == []  # no speed mode, no speed, no hand-back: the vehicle is plain SUMO's
    assert controller.commands == 0 and controller.truthful_steps == 6
    assert controller.attacked_ever == {"0"}  # it was under attack all the same
    assert [(t, gap) for t, gap, _ in seen] == [(k * DT_S, 20.0) for k in range(6)]  # the observers see the truth
    assert all(math.isnan(accel) for _, _, accel in seen)  # and no commanded acceleration (SUMO decides it)
    assert session.tracked == [k * DT_S for k in range(6)]  # its junction approach is followed all the same


def test_a_corrupted_step_is_commanded_and_the_next_truthful_one_handed_back():
    session, controller, seen = _drive(_Sometimes(corrupted_s=(1.0, 1.5, 2.5)), 6)
    assert [c[:2] for c in session.calls] == [
        (1.0, "mode"), (1.0, "speed"), (1.5, "speed"),  # taken over at the first corrupted step
        (2.0, "release"),  # a truthful step: SUMO drives it
        (2.5, "mode"), (2.5, "speed"),  # corrupted again
        (3.0, "release"),  # and handed back once; not again at the window's end
    ]
    assert controller.commands == 3 and controller.truthful_steps == 3
    assert [gap for _, gap, _ in seen] == [20.0, 20.0, 40.0, 40.0, 20.0, 40.0]


def test_a_corruption_the_model_drives_as_the_truth_is_not_commanded():
    # the gap is doubled in every step; the leader is 100 m ahead at 0.5 and 1.0 s, where neither the true nor the
    # doubled gap binds its follow speed (it accelerates freely either way), and 20 m ahead otherwise
    session, controller, seen = _drive(_Sometimes(corrupted_s=tuple(k * DT_S for k in range(5))), 5, gap_m={0.5: 100.0, 1.0: 100.0})
    assert [c[:2] for c in session.calls] == [
        (0.0, "mode"), (0.0, "speed"),
        (0.5, "release"),  # unaffected: SUMO drives it, as in plain SUMO
        (1.5, "mode"), (1.5, "speed"), (2.0, "speed"),  # binding again: commanded
        (2.5, "release"),
    ]
    assert controller.commands == 3 and controller.unaffected_steps == 2 and controller.truthful_steps == 0
    assert [(t, gap) for t, gap, _ in seen] == [(0.0, 40.0), (0.5, 200.0), (1.0, 200.0), (1.5, 40.0), (2.0, 40.0)]  # as received
    assert [math.isnan(accel) for _, _, accel in seen] == [False, True, True, False, False]  # SUMO's own accel in 0.5, 1.0
    assert session.tracked == [0.5, 1.0]  # its junction approach followed in the steps SUMO drove
    # --command-truth commands these steps too
    session, controller, _ = _drive(_Sometimes(corrupted_s=(0.0, 0.5)), 2, gap_m={0.0: 100.0, 0.5: 100.0}, hand_back_truth=False)
    assert controller.commands == 2 and controller.unaffected_steps == 0


def test_a_parked_car_is_sumos():
    # corrupted in every step, but parked off the road (a parking area) at 1.0 and 1.5 s
    session, controller, seen = _drive(_Sometimes(corrupted_s=(0.0, 0.5, 1.0, 1.5, 2.0)), 5, parked_s=(1.0, 1.5))
    assert [c[:2] for c in session.calls] == [
        (0.0, "mode"), (0.0, "speed"), (0.5, "speed"),
        (1.0, "release"),  # parked: handed back once, not commanded
        (2.0, "mode"), (2.0, "speed"),  # driving on, corrupted again
        (2.5, "release"),
    ]
    assert controller.commands == 3 and controller.truthful_steps == 0
    assert [t for t, _, _ in seen] == [0.0, 0.5, 2.0]  # its parked steps reach no observer


def test_a_forced_speed_or_a_relative_speed_alone_is_not_the_truth():
    session, controller, _ = _drive(_Sometimes(forced_s=(0.5,), dv_s=(1.0,)), 3)
    assert [c[:2] for c in session.calls] == [(0.5, "mode"), (0.5, "speed"), (1.0, "mode"), (1.0, "speed"), (1.5, "release")]
    assert (0.5, "speed", 3.0) in session.calls  # the forced speed itself
    assert (1.0, "mode", BASE_MODE | 1) in session.calls  # no faster than the true leader's safe speed: safe speed on


def test_command_truth_commands_every_step_of_the_window():
    session, controller, _ = _drive(_Sometimes(corrupted_s=(1.0,)), 4, hand_back_truth=False)
    assert [c[:2] for c in session.calls if c[1] != "mode"] == [
        (0.0, "speed"), (0.5, "speed"), (1.0, "speed"), (1.5, "speed"), (2.0, "release")]  # handed back at the window's end only
    assert session.calls[0] == (0.0, "mode", BASE_MODE)  # taken over at the window's first step
    assert controller.commands == 4 and controller.truthful_steps == 0


def test_the_paper_law_commands_every_step():
    # follow model "idm" (the ring): the paper's IDM law drives the ACC vehicle, whatever it receives
    from sumo_attacks.core.idm import IdmParams

    session = _Session()
    session.speed_cap_mps = lambda vid: None
    controller = AttackController(attack=_Sometimes(), targets=("0",), schedule=Schedule.single(0.0, 1.1),
                                  idm_for=lambda vid: IdmParams(2.6, 4.5, 4.0, 2.5, 1.0, 30.0), speed_mode=BASE_MODE)
    for k in range(3):
        session.time_s = k * DT_S
        controller.after_step(session)
    assert [c[1] for c in session.calls] == ["mode", "speed", "speed", "speed"]
    assert controller.truthful_steps == 0


LINK = ("f_0", False, True, False, ":j_0", "g", "s", 10.0)  # (lane, has priority, open, foe, via, state, ...)


class _Api:
    """The route, links and lane lengths of one approach: lane e_0 (100 m) ends at a yielding link to f."""

    class vehicle:
        @staticmethod
        def getRoute(vid):
            return ("e", "f")

        @staticmethod
        def getRouteIndex(vid):
            return 0

        @staticmethod
        def getNextLinks(vid):  # not asked: it draws from SUMO's random streams (jmIgnoreFoeProb)
            raise AssertionError("getNextLinks asked in a step SUMO drove")

    class lane:
        @staticmethod
        def getLength(lane):
            return 100.0

        @staticmethod
        def getLinks(lane):
            return [LINK] if lane == "e_0" else []


class _Place:
    def __init__(self):
        self._api, self.where = _Api(), ("e_0", 20.0)

    def lane_and_position(self, vid):
        return self.where


def test_a_handed_back_vehicle_keeps_how_it_enters_a_junction():
    from sumo_attacks.sumo.own_model import OwnModel

    place = _Place()
    own = OwnModel(place)
    own.track_approach("0")  # 80 m from the link: not yet approaching it
    assert not own._minor_link_ahead("0", ":j_0", None)
    place.where = ("e_0", 70.0)
    own.track_approach("0")  # 30 m: approaching through a yielding link
    place.where = (":j_0", 2.0)
    own.track_approach("0")  # inside the junction: unchanged
    assert own._minor_link_ahead("0", ":j_0", None)  # what a corrupted step inside the junction asks
    place.where = ("f_0", 1.0)
    own.track_approach("0")  # out on the next lane, far from its end
    assert not own._minor_link_ahead("0", ":j_0", None)
