"""The attack controller: takes over the attacked vehicles while their attack window is open.

Every step, for each targeted vehicle present in the simulation, it reads the vehicle's true
perception from SUMO, lets the attack corrupt it, computes the IDM acceleration with the
vehicle's own vType parameters on the corrupted input, clamps it to [xi, rho] =
[-emergency deceleration, accel] and commands v + a * dt through setSpeed, under a speed mode
that disables SUMO's safe-speed check (so SUMO does not quietly prevent the collision the
corrupted controller causes). When the window closes the vehicle is handed back to SUMO's own
IDM with the default speed mode. Vehicles not targeted are never touched.
With `follow_model="own"` (user networks) SUMO's own model of the vehicle takes the corrupted
input instead of the IDM law, and `junction_rules` keep SUMO's red lights, lane ends, slower lanes,
right of way and stops (sumo/session.py: junction_limit; docs/porting.md has the measurements),
and leave a vehicle parked off the road to SUMO; safe speed is on while the command is no faster
than SUMO's own safe speed for the true leader.
A step whose received (v, s, dv) is the truth (no forced speed, no mitigation acting) is not
commanded at all with the own model: SUMO drives the vehicle as in plain SUMO, and a vehicle
commanded before is handed back (`hand_back_truth`; off with --command-truth). So is a corrupted
step whose input the model drives as the truth (its follow speed for the received input equals the
one for the true input, e.g. BA's phantom too far ahead to bind): the corruption changes nothing
the model would drive, so SUMO drives it (`unaffected_steps`). So is a corrupted step with a junction
foe or a yielding link ahead whose command is at or above the truth's: safe speed is on in such a step, and
SUMO's own safe speed would cap the command at its own. So a taken-over vehicle differs from plain SUMO
only in the steps the attack's corruption changes.

Latency: the controller runs after SUMO's step to time t and commands the speed SUMO applies
over the step t -> t + dt. SUMO's own IDM works the same way (the speed of the next step is
computed from the state at t), so this is one step of actuation latency, the same as SUMO's:
with the `none` attack a controlled vehicle follows SUMO's own IDM trajectory to 1e-9 m/s
(tests/test_controller_sumo.py).

On a general network: targets may be chosen as they appear (`select`, e.g. a
`sumo_attacks.core.targets.TargetSelector`); a target that departs during a window is taken over in
the step it is first seen; one that leaves (arrives, teleports, is removed after a collision)
is forgotten without being commanded again. The desired speed v_d is SUMO's own cap,
min(vType maxSpeed, lane speed limit x the vehicle's speedFactor), read from the target's
subscription (`session.speed_cap_mps`). With no leader within the look-ahead SUMO reports none,
the gap is math.inf and the IDM law keeps only its free-road term a = alpha [1 - (v/v_d)^delta]
(the free-road fallback; dv = 0).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

from sumo_attacks.attacks.base import Attack
from sumo_attacks.core.idm import IdmParams, clamp, idm_acceleration_mps2
from sumo_attacks.core.perception import History, Perceived, Perception
from sumo_attacks.core.schedule import Schedule


SAFE_SPEED_TOLERANCE_MPS = 1e-9  # [m/s] a command this close to the true leader's safe speed is no faster
# SUMO sets a vehicle's next speed below 0.1 NUMERICAL_EPS (1e-3) x the step length to 0 (MSVehicle::executeMove,
# NUMERICAL_EPS_SPEED), before a TraCI speed replaces it: a commanded vehicle creeps on instead
HALT_SPEED_PER_STEP_S = 1e-4  # [m/s per s of step]


def _is_truth(received: Perceived, now: Perception) -> bool:
    """received's (v, s, dv) is Perceived.truth(now)'s, compared as tuples compare (without building it):
    identity first, so one NaN object equals itself."""
    chain = now.chain
    own = chain[0]
    own_v, v, gap, dv = own.speed_mps, received.speed_mps, received.gap_m, received.relative_speed_mps
    if not (v is own_v or v == own_v) or not (gap is own.gap_m or gap == own.gap_m):
        return False
    true_dv = chain[1 if len(chain) > 1 else 0].speed_mps - own_v  # now.leader_speed_mps - own_v
    return dv is true_dv or dv == true_dv


@dataclass
class AttackController:
    attack: Attack
    targets: tuple[str, ...]
    schedule: Schedule
    idm_for: Callable[[str], IdmParams]  # vehicle id -> its vType's IDM parameters
    emergency_decel_mps2: float = 9.0
    speed_mode: int = 0
    lookahead_m: float = 1000.0
    on_command: Callable[[str, Perception, Perceived, float], None] | None = None
    # the observers' hooks, (vid, truth, received, accel) after each command; the last added runs first
    command_hooks: list[Callable[[str, Perception, Perceived, float], None]] = field(default_factory=list)
    # mitigation (sumo_attacks/run/mitigation.py): (vid, truth, received) -> None (act on the received
    # data) or an object with `.perceived` and `.time_gap_factor` to act on instead; default off
    policy: Callable[[str, Perception, Perceived], object | None] | None = None
    on_release: Callable[[str, float], None] | None = None  # (vid, time_s): stops being commanded (handed back or left)
    select: Callable[[str, object], bool] | None = None  # (vehicle id, session) -> targeted? for vehicles not in `targets`
    emergency_decel_for: Callable[[str], float] | None = None  # per-vehicle xi; default emergency_decel_mps2
    # "idm": the paper's IDM law with the vType's parameters; "own": SUMO's own car-following model
    # of the vehicle (getFollowSpeed) fed the corrupted input (docs/porting.md)
    follow_model: str = "idm"
    # keep SUMO's junction rules for a commanded vehicle: red lights, lane ends and (safe speed on
    # while a junction foe is listed) right of way; they never bind on the paper's ring
    junction_rules: bool = True

    # follow_model "cacc": a sumo_attacks.run.cacc_control.CaccControl (the CACC law, fallback to ACC)
    cacc: object | None = None
    # follow_model "own": a step whose received (v, s, dv) is the truth (no forced speed, no mitigation)
    # is SUMO's own: the vehicle is not commanded in it (False: commanded like any other step)
    hand_back_truth: bool = True

    _present: set[str] = field(default_factory=set, init=False)
    _history: dict[str, History] = field(default_factory=dict, init=False)
    _onset: dict[str, Perception] = field(default_factory=dict, init=False)
    _params: dict[str, IdmParams] = field(default_factory=dict, init=False)
    _watching: set[str] = field(default_factory=set, init=False)
    _capped: dict[str, tuple[float, IdmParams]] = field(default_factory=dict, init=False)
    attacked_ever: set[str] = field(default_factory=set, init=False)
    commands: int = field(default=0, init=False)  # speeds commanded (one per taken-over vehicle and commanded step)
    _mode: dict[str, int] = field(default_factory=dict, init=False)  # speed mode set, when not speed_mode
    _xi_mps2: dict[str, float] = field(default_factory=dict, init=False)  # vehicle id -> its xi
    _commanded: set[str] = field(default_factory=set, init=False)  # under setSpeed since its last truthful step
    truthful_steps: int = field(default=0, init=False)  # steps handed to SUMO: the attack passed the truth
    # steps handed to SUMO: the corrupted input gave the own model's speed for the truth, or SUMO's safe speed
    # would cap it at the truth's (a junction foe ahead; follow model "own")
    unaffected_steps: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        self._targets = set(self.targets)

    def after_step(self, session) -> None:
        """Called once after every SUMO step, with SUMO's state at session.time_s."""
        for vid in session.departed_ids():
            if vid in self._targets or (self.select is not None and self.select(vid, session)):
                self._targets.add(vid)
                self._present.add(vid)
        for vid in session.arrived_ids():
            if vid in self._present:
                self._drop(vid, session)
        if not self._present:
            return
        t = session.time_s
        recording = self.schedule.recording(t, self.attack.history_s)
        active = self.schedule.active(t)
        if not (recording or active or self._onset or self._watching):
            return
        dt = session.step_length_s
        attack = self.attack
        vehicles_ahead, lookahead_m = attack.vehicles_ahead, self.lookahead_m
        needs_position = getattr(attack, "needs_position", False)
        histories, onset = self._history, self._onset
        for vid in sorted(self._present):
            if not (recording or active):
                self._release(vid, session)
                if vid in self._watching:  # between windows: stop reading it until the next one
                    self._watching.discard(vid)
                    session.forget(vid)
                continue
            self._watching.add(vid)
            now = session.perceive(vid, vehicles_ahead, lookahead_m)
            if now is not None and needs_position:
                now = dataclasses.replace(now, position_m=session.position_m(vid))
            if now is None:  # left the simulation within this step (not yet in the arrived list)
                if vid in self._commanded:
                    session.release_if_present(vid)  # e.g. teleporting: hand it back should it reappear
                self._drop(vid, session)
                continue
            if self.junction_rules and session.off_road(vid):  # parked: SUMO holds it until it drives on
                self._hand_back(vid, session)
                continue
            if session.on_opposite(vid):  # overtaking: TraCI's leader is not its model's (sumo/opposite_lanes.py)
                self._hand_back(vid, session)
                continue
            history = histories.get(vid)
            if history is None:
                history = histories[vid] = History(attack.history_s)
            history.append(now)
            if not active:
                self._release(vid, session)
                continue
            if vid not in onset:
                onset[vid] = now
                self.attacked_ever.add(vid)
            self._command(vid, now, history, session, dt)

    def _command(self, vid: str, now: Perception, history: History, session, dt: float) -> None:
        perceived = received = self.attack.perceive(now, history, self._onset[vid])
        chain = now.chain
        v_now = chain[0].speed_mps  # now.speed_mps, read once
        safe = None  # follow model "own": its speed for the true input (SUMO's own safe speed for the leader)
        truth_follow = math.inf  # follow model "own": that speed before the emergency floor below
        floor = 0.0  # follow model "own": the speed of its emergency deceleration, the lowest plain SUMO drives
        acting = True  # follow model "own": the step is one of the vehicle's action points (it plans anew)
        fallback = self.policy(vid, now, received) if self.policy is not None else None
        if fallback is not None:
            perceived = fallback.perceived
        elif (self.hand_back_truth and self.follow_model == "own" and perceived.forced_speed_mps is None
              and _is_truth(perceived, now)):
            self._truthful_step(vid, now, received, session)
            return
        if perceived.forced_speed_mps is not None:
            accel = (perceived.forced_speed_mps - v_now) / dt
            speed = max(0.0, perceived.forced_speed_mps)
        elif self.follow_model == "cacc":
            speed = self.cacc.command(vid, now, perceived, history, session, dt)
            accel = (speed - v_now) / dt
        elif self.follow_model == "own" and fallback is None and (
                held := session.held_speed(vid, now.time_s, v_now, dt)) is not None:
            # between its action points (vType actionStepLength) SUMO's own model keeps its acceleration
            # and plans nothing new, so no dawdling; safe speed stays on (docs/porting.md)
            speed = held
            accel = (speed - v_now) / dt
            safe, acting = speed, False
        elif self.follow_model == "own" and fallback is None:
            leader = chain[1].vehicle_id if len(chain) > 1 else ""
            xi = self._xi_mps2.get(vid)
            if xi is None:
                xi = self._xi(vid)
            v, gap, dv = perceived.speed_mps, perceived.gap_m, perceived.relative_speed_mps
            followed = session.follow_speed(vid, v, gap, v + dv, leader, dt)
            own_v, own_gap, leader_v = v_now, chain[0].gap_m, chain[1 if len(chain) > 1 else 0].speed_mps  # now.leader_speed_mps
            floor = max(0.0, own_v - xi * dt)  # no harder than the emergency deceleration
            speed = max(floor, followed)
            accel = (speed - own_v) / dt
            if not session.own_safe_speed_matches(vid):  # its model keeps state: SUMO's safe speed is not getFollowSpeed's
                safe = -math.inf
            elif _is_truth(perceived, now):
                safe, truth_follow = speed, followed
            else:  # SUMO's own follow speed for the true leader
                truth_follow = session.follow_speed(vid, own_v, own_gap, leader_v, leader, dt)
                safe = max(floor, truth_follow)
                if self.hand_back_truth and speed == safe:
                    # the corrupted input leaves the model's speed as the truth's (e.g. a hidden leader
                    # too far to bind): SUMO drives the step, as in plain SUMO
                    self._truthful_step(vid, now, received, session, unaffected=True)
                    return
        else:
            params = self._params.get(vid)
            if params is None:
                params = self._params[vid] = self.idm_for(vid)
            cap = session.speed_cap_mps(vid)
            if cap is not None and cap < params.desired_speed_mps:
                capped = self._capped.get(vid)
                if capped is None or capped[0] != cap:
                    capped = self._capped[vid] = (cap, dataclasses.replace(params, desired_speed_mps=cap))
                params = capped[1]
            if fallback is not None:
                params = dataclasses.replace(params, tau_s=params.tau_s * fallback.time_gap_factor)
            xi = self._xi(vid)
            raw = idm_acceleration_mps2(params, perceived.speed_mps, perceived.gap_m, perceived.relative_speed_mps)
            accel = clamp(raw, -xi, params.accel_mps2)
            speed = max(0.0, v_now + accel * dt)
        if self.junction_rules:
            limit, foe = session.junction_limit(vid, v_now, dt, commanded_mps=speed)
            own = safe is not None
            if (foe and own and acting and self.hand_back_truth and safe > -math.inf
                    and speed >= safe - SAFE_SPEED_TOLERANCE_MPS):
                # a foe or a yielding link ahead: safe speed would be on, and SUMO's own safe speed, no faster
                # than the truth's, would cap this command. It changes nothing SUMO would drive but what SUMO
                # adds itself (dawdling, the lane changer's requests, the emergency floor, the speed it plans
                # the link from), so SUMO drives the step (docs/porting.md; with --command-truth: commanded)
                self._truthful_step(vid, now, received, session, unaffected=True)
                return
        if vid not in self._commanded:
            session.take_over(vid, self.speed_mode)
            self._commanded.add(vid)
        if self.junction_rules:
            # with safe speed on (a foe or a yielding link ahead) SUMO's own junction approach caps the
            # command of its own car-following model; a lower command would change how SUMO plans the
            # vehicle's approach to the link (docs/porting.md: the spider)
            # between action points (acting False) SUMO plans nothing new: its limits of the last one hold
            if limit is not None and limit < speed and not (foe and own) and acting:
                speed = limit
                accel = (speed - v_now) / dt
        if safe is not None and acting:  # the own model's dawdling (Krauss sigma), which SUMO skips for a commanded vehicle
            dawdled = session.dawdle(vid, v_now, speed, dt)
            if dawdled != speed:
                speed = dawdled
                accel = (speed - v_now) / dt
            if safe > -math.inf:  # the lane changer's speed request, which the command replaces (sumo/lane_change.py)
                planned = min(safe, limit) if self.junction_rules and limit is not None else safe
                cap = session.lane_change_cap(vid, v_now, planned, speed, dt)
                if cap is not None and cap < speed:
                    speed = cap
                    accel = (speed - v_now) / dt
        emergency = None
        if self.junction_rules and acting:
            # a foe on a crossing junction lane that SUMO's safe speed stops the vehicle for harder than it
            # can: plain SUMO brakes at the emergency deceleration, commanded with safe speed off, as
            # safe speed on would take the harder stop (sumo/crossing_foes.py)
            emergency = session.path_leaders.emergency_speed(vid, v_now, dt)
            if emergency is not None and emergency < speed:
                speed = emergency
                accel = (speed - v_now) / dt
            else:
                emergency = None
        if safe is not None and 0.0 < speed < HALT_SPEED_PER_STEP_S * dt and not session.own_model.update.ballistic():
            # the own model's stop, as SUMO's Euler update ends it: a speed this small is 0 (it halves each
            # step behind a standing leader; plain SUMO's stops where the commanded one crept on, 3e-5 m/s on
            # a 0.5 s step, and SUMO's junction and waiting-time rules read the difference). Under the
            # ballistic update (also the one SUMO switches to for an action step longer than the step) a
            # car stops without creeping, and zeroing a small command is not SUMO's: on a 3x3 two-lane light
            # grid of Krauss cars with 1 s action steps it took the commanded truth from -0.08 % to -1.05 %
            speed = 0.0
            accel = -v_now / dt
        if self.junction_rules:
            mode = self.speed_mode | 1 if foe else self.speed_mode  # safe speed on while a junction foe is listed
            if own and speed <= safe + SAFE_SPEED_TOLERANCE_MPS:
                # safe speed also on while the command is no faster than SUMO's own safe speed for the true
                # leader: it then binds nothing, but SUMO registers a vehicle that ignores safe speed at the
                # links ahead as one that will not slow down, and vehicles at minor links wait for it
                mode |= 1
            at_floor = (floor > 0.0 and acting and safe is not None and safe > -math.inf
                        and speed <= floor + SAFE_SPEED_TOLERANCE_MPS)
            if foe and own and acting and safe > -math.inf and truth_follow < floor - SAFE_SPEED_TOLERANCE_MPS < speed:
                # SUMO's safe speed, which caps the command in a foe step, lies below the hardest plain SUMO brakes
                # (an attack drove the car too close): the cap is that floor, as in plain SUMO's finalizeSpeed
                speed, at_floor = floor, True
                accel = (speed - v_now) / dt
            if at_floor and speed < floor:  # a junction rule's stop below it, say: plain SUMO brakes no harder
                speed = floor
                accel = (speed - v_now) / dt
            if emergency is not None or at_floor:
                # at its emergency deceleration, as far as plain SUMO ever brakes (MSCFModel::finalizeSpeed):
                # there SUMO's own safe speed, when lower still (a speed sign switched, a stop SUMO's model saw
                # first), would brake the commanded vehicle harder than plain SUMO's: safe speed off
                mode &= ~1
            if self._mode.get(vid, self.speed_mode) != mode:
                session.take_over(vid, mode)
                self._mode[vid] = mode
        if not math.isfinite(speed):
            raise ArithmeticError(f"attack {self.attack.name} gave vehicle {vid} a non-finite speed at t={now.time_s}")
        if (speed == 0.0 and safe is not None and safe < HALT_SPEED_PER_STEP_S * dt and acting and self.junction_rules
                and self._mode.get(vid, self.speed_mode) & 1 and len(chain) > 1
                and session.lane_and_position(chain[1].vehicle_id)[0] != session.lane_and_position(vid)[0]):
            # a stop behind a leader on a lane ahead (in the junction, or after it) that SUMO's own safe
            # speed holds as well (its follow speed for the leader is as small, and SUMO makes it 0):
            # commanded as the vehicle's speed cap, which safe speed brings down to SUMO's own. SUMO plans the
            # step's link requests from the commanded speed before the leaders beyond the link: a command
            # of 0 requests no link (MSVehicle::planMoveInternal) where plain SUMO's car keeps requesting,
            # and the vehicles that yield to it drove on (at a junction that does not keep clear: at one
            # that does, plain SUMO withdraws the request into a jammed exit too)
            cap = session.speed_cap_mps(vid)
            if cap is not None and cap > 0.0:
                speed = cap
        if (self.junction_rules and foe and own and acting and safe > -math.inf and 0.0 < speed
                and speed >= safe - SAFE_SPEED_TOLERANCE_MPS and self._mode.get(vid, self.speed_mode) & 1):
            # SUMO's safe speed decides the step: the command is the speed SUMO plans the link from, as for
            # plain SUMO's car (sumo/link_planning.py); a command below the truth's (the corruption's braking,
            # dawdling) is kept
            speed = max(speed, session.planning_speed(vid, v_now, chain, dt))
        session.command_speed(vid, speed)
        self.commands += 1
        self._notify(vid, now, received, accel)

    def _notify(self, vid: str, now: Perception, received: Perceived, accel: float) -> None:
        """The observers' hooks, after each step of a vehicle in its window (accel NaN: SUMO drove it)."""
        for hook in self.command_hooks:
            hook(vid, now, received, accel)
        if self.on_command is not None:
            self.on_command(vid, now, received, accel)

    def _truthful_step(self, vid: str, now: Perception, received: Perceived, session, unaffected: bool = False) -> None:
        """The attack passed the truth, or (unaffected) an input SUMO's model drives as the truth or SUMO's
        safe speed caps at the truth's: SUMO drives the vehicle in this step, as in plain SUMO."""
        self._hand_back(vid, session)
        if self.junction_rules:
            session.track_approach(vid)  # how it enters a junction, for a corrupted step inside it
        if unaffected:
            self.unaffected_steps += 1
        else:
            self.truthful_steps += 1
        self._notify(vid, now, received, math.nan)

    def _hand_back(self, vid: str, session) -> None:
        """SUMO drives the vehicle from this step on (if it was commanded)."""
        if vid in self._commanded:
            session.release(vid)
            self._commanded.discard(vid)
            self._mode.pop(vid, None)

    def _xi(self, vid: str) -> float:
        """The vehicle's emergency deceleration xi (read once per vehicle)."""
        got = self._xi_mps2.get(vid)
        if got is None:
            got = self._xi_mps2[vid] = (self.emergency_decel_for(vid) if self.emergency_decel_for is not None
                                        else self.emergency_decel_mps2)
        return got

    def add_command_hook(self, hook: Callable[[str, Perception, Perceived, float], None]) -> None:
        """Call hook(vid, truth, received, accel) after each command (the observers' attach)."""
        self.command_hooks.insert(0, hook)

    def release_all(self, session) -> None:
        """Hand back every vehicle still under attack (detach); the rest is forgotten."""
        for vid in sorted(self._present):
            if vid in self._commanded:
                session.release_if_present(vid)
            self._drop(vid, session, left=False)

    def take_in(self, vehicle_ids, session) -> None:
        """Vehicles already in the simulation when the controller starts (attach mid-run): candidates
        as if they departed now, by the same rules (listed targets, `select`)."""
        for vid in vehicle_ids:
            if vid in self._targets or (self.select is not None and self.select(vid, session)):
                self._targets.add(vid)
                self._present.add(vid)

    def abandon(self, time_s: float | None) -> None:
        """Forget every vehicle without a word to SUMO: the simulation is closed, or another one runs."""
        for vid in sorted(self._present):
            if self._onset.pop(vid, None) is not None and self.on_release is not None:
                self.on_release(vid, time_s)
        for state in (self._present, self._history, self._onset, self._params, self._watching, self._capped, self._mode,
                      self._xi_mps2, self._commanded):
            state.clear()

    def _release(self, vid: str, session) -> None:
        self._mode.pop(vid, None)
        if vid in self._onset:
            if vid in self._commanded:
                session.release(vid)
                self._commanded.discard(vid)
            del self._onset[vid]
            if self.on_release is not None:
                self.on_release(vid, session.time_s)

    def _drop(self, vid: str, session, left: bool = True) -> None:
        """The vehicle `left` the simulation (arrived, removed), or the controller detaches: forget it
        without commanding it."""
        self._present.discard(vid)
        self._mode.pop(vid, None)
        self._commanded.discard(vid)
        self._watching.discard(vid)
        self._capped.pop(vid, None)
        self._xi_mps2.pop(vid, None)
        if self._onset.pop(vid, None) is not None and self.on_release is not None:
            self.on_release(vid, session.time_s)
        self._history.pop(vid, None)
        session.forget(vid, left=left)
