"""The speed mode of a vehicle commanded with its own car-following model (run/controller.py,
docs/porting.md, junction rules): safe speed on while the command is no faster than SUMO's own
safe speed for the true leader, off where the attack makes it faster; and in steps with a junction
foe, SUMO's own approach caps the command instead of the plug-in's copy of it. No SUMO.
"""

from __future__ import annotations

import pytest

from controller_fakes import OneCarSession
from sumo_attacks.attacks import build_attack
from sumo_attacks.core.perception import Perception, VehicleState
from sumo_attacks.core.schedule import Schedule
from sumo_attacks.run.controller import AttackController

DT_S = 0.5
BASE_MODE = 24  # right of way and red lights on, safe speed off


class _OwnModelSession(OneCarSession):
    """The calls the controller makes with follow_model "own", answered from one fixed perception."""

    def __init__(self, perception: Perception, stateless: bool = True, limit=None, foe: bool = False, dawdle_mps: float = 0.0,
                 held_accel_mps2: float | None = None):
        super().__init__(perception.time_s, DT_S)
        self.perception, self.stateless, self.limit, self.foe = perception, stateless, limit, foe
        self.held_accel_mps2 = held_accel_mps2  # not None: the step is not one of the car's action points
        self.dawdle_mps = dawdle_mps  # what the own model's dawdling takes off every plan
        self.planned: list[float] = []
        self.modes: list[int] = []
        self.commanded: list[float] = []
        self.asked: list[tuple[float, float, float]] = []  # follow_speed's inputs (speed, gap, leader speed)

    def perceive(self, vid, vehicles_ahead, lookahead_m):
        return self.perception

    def follow_speed(self, vid, speed, gap, leader_speed, leader_id, dt):
        self.asked.append((speed, gap, leader_speed))
        return min(speed + 2.6 * dt, 30.0, leader_speed + 0.1 * gap)  # faster with a larger gap

    def own_safe_speed_matches(self, vid):
        return self.stateless

    def junction_limit(self, vid, speed, dt, commanded_mps=None):
        return self.limit, self.foe

    def held_speed(self, vid, time_s, speed, dt):
        return None if self.held_accel_mps2 is None else max(0.0, speed + self.held_accel_mps2 * dt)

    def dawdle(self, vid, speed, planned, dt):
        self.planned.append(planned)
        return max(0.0, planned - self.dawdle_mps)

    def planning_speed(self, vid, speed, chain, dt):
        return min(speed + 2.6 * dt, 30.0)  # the leader is past the link: the free road (sumo/link_planning.py)

    def lane_change_cap(self, vid, speed, planned, command, dt):
        return None  # no lane changer here

    def take_over(self, vid, speed_mode):
        self.modes.append(speed_mode)

    def command_speed(self, vid, speed):
        self.commanded.append(speed)

    def speed_cap_mps(self, vid):
        return None


def _chain(leader_gap_m: float, leader_mps: float) -> tuple[VehicleState, ...]:
    """A car at 10 m/s, its leader leader_gap_m ahead at leader_mps, the next one 60 m further on."""
    return (VehicleState("0", 10.0, leader_gap_m, 5.0), VehicleState("1", leader_mps, 60.0, 5.0),
            VehicleState("2", 12.0, 1e9, 5.0))


def _drive(attack: str, params: dict | None = None, leader_gap_m: float = 20.0, leader_mps: float = 8.0,
           **session_args) -> _OwnModelSession:
    session = _OwnModelSession(Perception(10.0, _chain(leader_gap_m, leader_mps)), **session_args)
    if params is None:
        params = {"hidden": 1, "max_gap_m": 500.0} if attack == "ba" else {}
    controller = AttackController(attack=build_attack(attack, params), targets=("0",), schedule=Schedule.single(0.0, 1e9),
                                  idm_for=lambda vid: pytest.fail("the IDM law is not used here"), speed_mode=BASE_MODE, follow_model="own",
                                  hand_back_truth=False)  # the command path itself, for the truth too (--command-truth)
    controller.after_step(session)
    assert len(session.commanded) == 1
    return session


def test_truth_runs_with_safe_speed_on():
    session = _drive("truth")
    assert session.modes[-1] == BASE_MODE | 1
    assert session.commanded == [pytest.approx(10.0)]  # min(10 + 1.3, 8 + 2)


def test_an_attack_that_makes_the_car_faster_runs_with_safe_speed_off():
    session = _drive("ba")  # the leader hidden: the gap seems 85 m
    assert session.commanded[0] > 10.0 + 1e-6
    assert session.modes[-1] == BASE_MODE


def test_the_truth_asks_the_own_model_once_a_corrupted_input_twice():
    assert _drive("truth").asked == [(10.0, 20.0, 8.0)]  # its command is the true leader's safe speed
    assert _drive("ba").asked == [(10.0, 80.0, 12.0), (10.0, 20.0, 8.0)]  # the corrupted input (s1 + s2), then the truth


def test_a_corrupted_relative_speed_alone_is_not_the_truth():
    # own speed and gap true, the leader reported 3 m/s faster: the command is faster than the true
    # leader's safe speed, so safe speed stays off, and the own model is asked for the truth too
    session = _drive("offset", {"gap_offset_m": 0.0, "speed_offset_mps": 3.0})
    assert session.asked == [(10.0, 20.0, 11.0), (10.0, 20.0, 8.0)]
    assert session.commanded[0] > 10.0 + 1e-6
    assert session.modes[-1] == BASE_MODE


def test_a_model_with_state_keeps_safe_speed_off():
    session = _drive("truth", stateless=False)
    assert session.modes[-1] == BASE_MODE


def test_junction_limit_caps_the_command_unless_a_foe_turns_safe_speed_on():
    assert _drive("truth", limit=6.0).commanded == [pytest.approx(6.0)]
    foe = _drive("truth", limit=6.0, foe=True)
    # SUMO's own approach (safe speed) caps it instead, from the speed it plans the link from: the free road
    # here (the leader past the link), as plain SUMO's car plans it (sumo/link_planning.py)
    assert foe.commanded == [pytest.approx(11.3)]
    assert foe.modes[-1] == BASE_MODE | 1


def test_in_a_foe_step_only_a_command_at_the_truths_speed_or_above_is_raised_to_the_planning_speed():
    assert _drive("ba", foe=True).commanded == [pytest.approx(11.3)]  # faster than the truth (10): raised too
    slower = _drive("offset", {"gap_offset_m": -10.0, "speed_offset_mps": 0.0}, foe=True)  # the leader seems closer
    assert slower.commanded[0] < 10.0 - 1e-6  # the corruption's own braking, not raised
    dawdled = _drive("truth", foe=True, dawdle_mps=0.5)  # a dawdling car keeps its dawdled command (below the truth's)
    assert dawdled.commanded == [pytest.approx(9.5)]


def test_the_command_is_dawdled_after_the_junction_limit_and_keeps_safe_speed_on():
    # truth plans min(10 + 1.3, 8 + 2) = 10, a red light allows 6.5: dawdling starts from 6.5, as in SUMO (its plan
    # v_max holds the junction's stop speed), and the dawdled 6.0 is sent, under safe speed (no faster than the truth's)
    session = _drive("truth", limit=6.5, dawdle_mps=0.5)
    assert session.planned == [pytest.approx(6.5)]
    assert session.commanded == [pytest.approx(6.0)]
    assert session.modes[-1] == BASE_MODE | 1


def test_a_command_at_the_emergency_deceleration_runs_with_safe_speed_off():
    # the same step, dawdled to 5.5 = 10 - 9 x 0.5: as hard as plain SUMO ever brakes, where SUMO's own safe speed,
    # if lower still (a speed sign's step, a stop its model saw first), would brake the car harder than plain SUMO's
    session = _drive("truth", limit=6.0, dawdle_mps=0.5)
    assert session.commanded == [pytest.approx(5.5)]
    assert session.modes[-1] == BASE_MODE
    session = _drive("truth", limit=6.0, dawdle_mps=0.4)  # 5.6: safe speed stays on
    assert session.commanded == [pytest.approx(5.6)] and session.modes[-1] == BASE_MODE | 1
    session = _drive("truth", limit=4.0)  # a stop asking for more than that: plain SUMO brakes no harder
    assert session.commanded == [pytest.approx(5.5)] and session.modes[-1] == BASE_MODE


def test_an_attack_command_is_dawdled_too():
    faster = _drive("ba").commanded[0]
    session = _drive("ba", dawdle_mps=0.5)
    assert session.commanded == [pytest.approx(faster - 0.5)]


def test_between_action_points_the_car_keeps_its_acceleration_undawdled_under_safe_speed():
    session = _drive("ba", held_accel_mps2=-1.0, dawdle_mps=0.5)  # the attack would make it faster: it is not asked
    assert session.commanded == [pytest.approx(10.0 - 1.0 * DT_S)]
    assert session.planned == []  # no dawdling between action points
    assert session.modes[-1] == BASE_MODE | 1


class _Update:
    def __init__(self, ballistic: bool):
        self._ballistic = ballistic

    def ballistic(self) -> bool:
        return self._ballistic


class _CreepingSession(_OwnModelSession):
    """The own model's follow speed a creep (1e-5 m/s: its leader stands just ahead), under SUMO's Euler
    or ballistic update."""

    def __init__(self, perception: Perception, ballistic: bool):
        super().__init__(perception)
        self.own_model = type("OwnModel", (), {"update": _Update(ballistic)})()

    def follow_speed(self, vid, speed, gap, leader_speed, leader_id, dt):
        self.asked.append((speed, gap, leader_speed))
        return 1e-5


@pytest.mark.parametrize("ballistic", [False, True])
def test_a_creeping_command_is_a_halt_under_the_euler_update_only(ballistic):
    """SUMO's Euler update makes a next speed below 1e-4 m/s per second of step 0 (a car behind a standing
    leader halves its speed each step until then); its ballistic update stops a car without creeping, and
    the command stays the own model's speed there."""
    chain = (VehicleState("0", 2e-5, 0.5, 5.0), VehicleState("1", 0.0, 1e9, 5.0))
    session = _CreepingSession(Perception(10.0, chain), ballistic)
    controller = AttackController(attack=build_attack("truth", {}), targets=("0",), schedule=Schedule.single(0.0, 1e9),
                                  idm_for=lambda vid: pytest.fail("the IDM law is not used here"), speed_mode=BASE_MODE,
                                  follow_model="own", hand_back_truth=False, junction_rules=False)
    controller.after_step(session)
    assert session.commanded == [pytest.approx(1e-5) if ballistic else 0.0]


def test_in_a_foe_step_safe_speed_below_the_emergency_deceleration_is_capped_there_with_safe_speed_off():
    # the true leader 2 m ahead at 2 m/s: SUMO's safe speed for it, 2.2, is below 10 - 9 x 0.5 = 5.5, the
    # hardest plain SUMO brakes; BA hides it (the next car, 62 m on): the command would be 11.3 under safe speed,
    # which SUMO would take down to 2.2 unclamped (-15.6 m/s2; PA on a Krauss grid: -11.86)
    session = _drive("ba", leader_gap_m=2.0, leader_mps=2.0, foe=True)
    assert session.commanded == [pytest.approx(5.5)]
    assert session.modes[-1] == BASE_MODE
    assert _drive("ba", leader_gap_m=2.0, leader_mps=2.0).commanded[0] > 11.0  # without a foe: the attack's speed


class _HandingBackSession(_OwnModelSession):
    """_OwnModelSession that also answers the calls of a step handed to SUMO."""

    def __init__(self, perception: Perception, **kwargs):
        super().__init__(perception, **kwargs)
        self.released: list[str] = []
        self.tracked: list[str] = []

    def release(self, vid):
        self.released.append(vid)

    def track_approach(self, vid):
        self.tracked.append(vid)


def _handing_back(attack: str, params: dict, foes: list[bool]) -> tuple[_HandingBackSession, AttackController]:
    """The car of _drive, run as `run` runs an attack (hand_back_truth on), one step per entry of foes."""
    chain = _chain(20.0, 8.0)
    session = _HandingBackSession(Perception(10.0, chain))
    controller = AttackController(attack=build_attack(attack, params), targets=("0",), schedule=Schedule.single(0.0, 1e9),
                                  idm_for=lambda vid: pytest.fail("the IDM law is not used here"), speed_mode=BASE_MODE,
                                  follow_model="own", junction_rules=True)
    for k, foe in enumerate(foes):
        session.foe = foe
        session.time_s = session.perception.time_s + k * DT_S
        session.perception = Perception(session.time_s, chain)
        controller.after_step(session)
    return session, controller


def test_in_a_foe_step_a_command_at_the_truths_speed_or_above_is_handed_to_sumo():
    # BA hides the leader: 11.3 m/s against the truth's 10. With a foe, safe speed is on and SUMO's own safe
    # speed (at most the truth's) caps it: the command changes nothing SUMO would drive, so SUMO drives the step,
    # with its own dawdling, link planning and emergency floor (docs/porting.md)
    session, controller = _handing_back("ba", {"hidden": 1, "max_gap_m": 500.0}, [True])
    assert session.commanded == [] and session.modes == []
    assert controller.unaffected_steps == 1 and controller.commands == 0
    assert session.tracked == ["0"]
    # without a foe the faster command is the attack's own, with safe speed off
    session, controller = _handing_back("ba", {"hidden": 1, "max_gap_m": 500.0}, [False])
    assert session.commanded == [pytest.approx(11.3)] and session.modes == [BASE_MODE]
    assert controller.unaffected_steps == 0


def test_in_a_foe_step_a_command_below_the_truths_speed_stays_commanded():
    # the leader seems 10 m closer: the corruption's own braking, which SUMO's safe speed does not reach
    session, controller = _handing_back("offset", {"gap_offset_m": -10.0, "speed_offset_mps": 0.0}, [True])
    assert len(session.commanded) == 1 and session.commanded[0] < 10.0 - 1e-6
    assert controller.unaffected_steps == 0 and session.released == []


def test_a_commanded_car_is_released_in_the_foe_step_that_hands_it_to_sumo():
    session, controller = _handing_back("ba", {"hidden": 1, "max_gap_m": 500.0}, [False, True, False])
    assert session.commanded == [pytest.approx(11.3)] * 2  # the steps without a foe
    assert session.released == ["0"]  # the foe step: setSpeed(-1) and SUMO's speed mode before SUMO moves it
    assert session.modes == [BASE_MODE, BASE_MODE]  # taken over again after it
    assert controller.unaffected_steps == 1 and controller.commands == 2
