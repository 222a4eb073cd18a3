"""The engine: the per-step work of an attack, as a traci StepListener on a connection it is given.

After every SUMO step it lets the attack controller take over the targets whose window is open,
perceive, attack, command and hand back (sumo_attacks/run/controller.py), feeds the observers
(detectors, mitigation), and collects SUMO's collisions. It never starts, steps or closes SUMO:
the runner (sumo_attacks/run/runner.py) or the user's own TraCI script does, which is how SUMO's
own `simpla` plug-in works too.

What it changes on the user's vehicles: only the targets, only while their window is open (speed
mode and setSpeed; docs/porting.md); at `detach` every vehicle still under attack is handed back
to SUMO, in the user's latest speed mode (sumo/hand_over.py). Subscriptions: it subscribes
the targets and their leader chains (speed, allowed speed, lane, position) and asks their leaders;
on a simulation someone else started it never unsubscribes or changes a subscription's parameter,
so the user's own subscriptions of the same vehicles stay as they were, and over libsumo it asks
instead of subscribing (a user's remove of a subscribed vehicle breaks libsumo's next steps;
sumo/subscriptions.py).

Its simulation's life: each step it first reads SUMO's clock. A clock that went back means another
simulation (libsumo keeps step listeners across simulations; traci.load): the engine stops itself,
says so once and touches nothing. A clock that did not move (simulationStep(t) with t not after
the current time) is no step. A clock that moved several steps (simulationStep(t) with a target
time) means steps it could not act in: counted (`unseen_steps`), said once. traci.close() removes
the listener; libsumo's close() does not, and `detach` after either asks SUMO nothing.
"""

from __future__ import annotations

import logging
import math
from typing import Callable, Sequence

from traci.step import StepListener

from sumo_attacks.attacks import build_attack
from sumo_attacks.core.idm import IdmParams
from sumo_attacks.core.targets import TargetSelector
from sumo_attacks.run.config import AttackPlan
from sumo_attacks.run.controller import AttackController
from sumo_attacks.sumo.junction_types import zipper_junctions
from sumo_attacks.sumo.opposite_lanes import opposite_lanes
from sumo_attacks.sumo.session import SumoSession

log = logging.getLogger(__name__)

SUMO_DEFAULT_IDM_DELTA = 4.0
CLOCK_TOLERANCE_S = 1e-6  # [s] SUMO's clock ticks in whole milliseconds


class AttackEngine(StepListener):
    """One attack plan on one SUMO connection."""

    def __init__(
        self,
        session: SumoSession,
        plan: AttackPlan,
        *,
        targets: Sequence[str] | None = None,
        idm_for: Callable[[str], IdmParams] | None = None,
        emergency_decel_mps2: float | None = None,
        delta_of: Callable[[str], float] | None = None,
        vtype_of: Callable[[str], object | None] | None = None,
        observers: Sequence = (),
        control_baseline: bool = False,
        cacc=None,
        junction_rules: bool = True,
    ):
        """`targets` fixes the targeted ids (the ring); otherwise the plan's target spec selects
        vehicles as they depart. `idm_for` gives a vehicle's IDM parameters (default: read from
        SUMO, delta from `delta_of(type id)`, SUMO's default 4 without it). `junction_rules`: keep
        SUMO's red lights, lane ends, slower lanes and junction foes for the taken-over vehicles
        (off only where the network has none, the generated ring)."""
        self.session = session
        self.plan = plan
        self.attack = build_attack(plan.attack, plan.params_dict)
        self.selector = None if targets is not None else TargetSelector(plan.target_spec)
        self._params: dict[str, dict] = {}
        self._delta_of = delta_of
        if vtype_of is not None:  # vType id -> its VTypeInfo, where the files define it (own follow model)
            session.vtype_of = vtype_of
        self.collisions: list[dict] = []  # first report of each (collider, victim) pair
        self._pairs: set[tuple[str, str]] = set()
        self.observers = list(observers)
        self.controller = None
        if plan.attack != "none" or control_baseline:
            self.controller = AttackController(
                attack=self.attack,
                targets=tuple(targets or ()),
                schedule=plan.schedule,
                idm_for=idm_for or self._idm_from_sumo,
                emergency_decel_mps2=emergency_decel_mps2 if emergency_decel_mps2 is not None else 9.0,
                speed_mode=plan.speed_mode,
                lookahead_m=plan.lookahead_m,
                select=self.selector,
                emergency_decel_for=None if emergency_decel_mps2 is not None else self._emergency_decel,
                follow_model=plan.follow_model,
                cacc=cacc,
                junction_rules=junction_rules,
                hand_back_truth=not plan.command_truth,
            )
        for observer in self.observers:
            if hasattr(observer, "attach"):
                observer.attach(self.controller)
        self.listener_id: int | None = None
        self.steps = 0
        self.last_time_s: float | None = None  # SUMO's clock at the last step the engine ran (or at attach)
        self.unseen_steps = 0  # SUMO steps made inside one simulationStep(t) call, before the one the engine ran after
        self.stopped: str | None = None  # why the engine stopped itself (its simulation is gone), once it has

    # the StepListener ---------------------------------------------------------------------------
    def step(self, t=0) -> bool:
        if self.stopped is not None:
            return False
        session = self.session
        now = session.read_clock_s()
        last = self.last_time_s
        if last is not None:
            if now < last - CLOCK_TOLERANCE_S:
                self._stop(f"the simulation's clock went back from {last:g} s to {now:g} s, so this is another simulation "
                           "than the one it was attached to (libsumo keeps step listeners across simulations: call "
                           "detach() before close())")
                return False  # traci's and libsumo's step manager remove the listener
            if now <= last + CLOCK_TOLERANCE_S:
                return True  # simulationStep(t) with t not after the current time: SUMO made no step
            self._count_unseen(now - last, t)
        self.last_time_s = now
        session.begin_step(now)
        self.steps += 1
        if self.controller is not None:
            self.controller.after_step(session)
        elif self.selector is not None:
            for vid in session.departed_ids():
                self.selector(vid, session)
        for observer in self.observers:
            observer.after_step(session)
        for time_s, collider, victim, kind in session.collisions_now():
            if (collider, victim) not in self._pairs:
                self._pairs.add((collider, victim))
                self.collisions.append({"time_s": time_s, "collider": collider, "victim": victim, "kind": kind})
        return True

    def _count_unseen(self, advanced_s: float, target_s) -> None:
        """SUMO made more than one step since the last one the engine ran after: simulationStep(t) with a
        target time runs the step listeners once per call, after the last of its steps."""
        steps = round(advanced_s / self.session.step_length_s)
        if steps <= 1:
            return
        if not self.unseen_steps:
            log.warning("sumo_attacks: simulationStep(%g) advanced SUMO %d steps (%g s to %g s) in one call, and the "
                        "attack acts once per simulationStep call, not per SUMO step: in the %d steps before the last one "
                        "it did not act (a target it had commanded kept that speed, the others drove as SUMO drives them, "
                        "no vehicle was taken over) and saw no collision. Call simulationStep() without a target time for "
                        "an attack in every step (said once; run.json counts them as unseen_steps)",
                        target_s, steps, self.last_time_s, self.last_time_s + advanced_s, steps - 1)
        self.unseen_steps += steps - 1

    def _stop(self, reason: str) -> None:
        """The simulation is gone: forget every vehicle without a word to SUMO, and run no more."""
        self.stopped = reason
        log.warning("sumo_attacks: the attack (%s, targets %s) stops: %s", self.plan.attack, self.plan.targets, reason)
        if self.controller is not None:
            self.controller.abandon(self.last_time_s)

    # lifecycle ----------------------------------------------------------------------------------
    def attach(self) -> "AttackEngine":
        """Add the step listener. Vehicles already driving (attach mid-run) are candidates like the
        ones that depart later: the same target rules, the same seeded draw."""
        session = self.session
        self.last_time_s = session.time_s
        driving = sorted(session.vehicle_ids())
        if self.controller is not None:
            self.controller.take_in(driving, session)
        elif self.selector is not None:
            for vid in driving:
                self.selector(vid, session)
        self.listener_id = session.add_listener(self)
        if session.sublane_resolution_m() > 0 and self.plan.attack != "none":
            log.warning("the simulation runs SUMO's sublane model (lateral-resolution %g m): in the steps the attack "
                        "commands, the speed changes SUMO's lane-change model asks for (SL2015 asks for many) are read back "
                        "one step late, and only its slowdowns of Krauss and IDM vehicles: a truthful run commanded in every "
                        "step drove 2.7 %% slower than plain SUMO on a motorway with ramps (7.7 %% before they were read "
                        "back), and 1.1 %% slower with IDM cars (25.9 %%; docs/porting.md)",
                        session.sublane_resolution_m())
        net_file = session.option("net-file")
        zippers = zipper_junctions(net_file) if net_file and self.plan.attack != "none" else ()
        if zippers:
            log.warning("the network has %d zipper junction(s) (%s): in the steps the attack commands, SUMO's zipper "
                        "merging speed is lost (TraCI's setSpeed replaces it, in every speed mode), so a commanded "
                        "vehicle may brake late at the merge (docs/porting.md)", len(zippers), ", ".join(sorted(zippers)[:3]))
        if net_file and self.plan.attack != "none" and opposite_lanes(net_file):
            log.warning("the network has opposite-direction lanes for overtaking: while an attacked vehicle overtakes on "
                        "one, SUMO drives it and the attack does not act (TraCI's leader there is that lane's own-direction "
                        "one, not what SUMO's model follows; sumo/opposite_lanes.py)")
        return self

    def cleanUp(self) -> None:
        """traci's step manager calls this when it removes the listener: at remove(), after step() returned
        False, and at traci.close(), which removes every listener of its connection."""
        self.listener_id = None

    def remove(self) -> None:
        """Remove the step listener (libsumo keeps listeners per process, across simulations)."""
        if self.listener_id is not None:
            listener_id, self.listener_id = self.listener_id, None
            self.session.remove_listener(listener_id)

    def detach(self) -> None:
        """Remove the listener and hand every vehicle still under attack back to SUMO; when the simulation
        is closed or another one runs, forget them without asking SUMO anything."""
        self.remove()
        if self.stopped is None and not self._same_simulation():
            self.stopped = "the simulation was closed before detach()"
        if self.controller is not None:
            if self.stopped is None:
                self.controller.release_all(self.session)
            else:
                self.controller.abandon(self.last_time_s)

    def _same_simulation(self) -> bool:
        """Whether the simulation the engine ran in is still the one behind the connection, and open."""
        if not self.session.is_open:
            return False
        try:
            now = self.session.read_clock_s()
        except Exception:  # noqa: BLE001 - a connection that broke: nothing is left to hand back
            return False
        return self.last_time_s is None or now >= self.last_time_s - CLOCK_TOLERANCE_S

    # results ------------------------------------------------------------------------------------
    def step_counts(self) -> dict[str, int]:
        """run.json's counts of the windows' steps: commanded, and driven by SUMO because the attack passed
        the truth (`truthful_steps`) or an input the own model drives as the truth, or one SUMO's safe speed
        would cap at the truth's in a step with a junction foe (`unaffected_steps`)."""
        c = self.controller
        return {key: getattr(c, key) if c is not None else 0 for key in ("commands", "truthful_steps", "unaffected_steps")}

    @property
    def attacked(self) -> list[str]:
        return sorted(self.controller.attacked_ever) if self.controller is not None else []

    @property
    def targeted(self) -> list[str]:
        if self.selector is not None:
            return sorted(self.selector.matched)
        return sorted(self.controller.targets) if self.controller is not None else []

    # parameters read from SUMO (a user's network) -------------------------------------------------
    def _car_following(self, vid: str) -> dict:
        got = self._params.get(vid)
        if got is None:
            got = self._params[vid] = self.session.idm_parameters(vid)
            if not math.isfinite(got["delta"]):
                type_id = self.session.vehicle_type(vid)
                got["delta"] = self._delta_of(type_id) if self._delta_of is not None else SUMO_DEFAULT_IDM_DELTA
        return got

    def _idm_from_sumo(self, vid: str) -> IdmParams:
        p = self._car_following(vid)
        return IdmParams(p["accel_mps2"], p["decel_mps2"], p["delta"], p["min_gap_m"], p["tau_s"], p["max_speed_mps"])

    def _emergency_decel(self, vid: str) -> float:
        return self._car_following(vid)["emergency_decel_mps2"]
