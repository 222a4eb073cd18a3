"""The one door to SUMO: start, step, read, command and close one simulation.

The backend is an argument, not an import-time switch: "libsumo" (default, in-process, one
simulation per process) or "traci" (a sumo or sumo-gui process over a socket). Nothing here is
imported or started before `SumoSession.start`. Everything else in the package receives plain
data from this class and never touches libsumo/traci itself.
"""

from __future__ import annotations

import contextlib
import importlib
import math
from typing import Any

from sumo_attacks.core.errors import ConfigError, SimulationError
from sumo_attacks.sumo.connection import connect_traci, error_types, float_or, first_line, raw_libsumo
from sumo_attacks.sumo.hand_over import HandOver
from sumo_attacks.sumo.leader_chain import perceive as _read_chain
from sumo_attacks.sumo.opposite_lanes import OppositeDriving
from sumo_attacks.sumo.options import is_true
from sumo_attacks.sumo.own_model import OwnModel
from sumo_attacks.sumo.overlap_leaders import OverlapLeaders
from sumo_attacks.sumo.path_leaders import PathLeaders
from sumo_attacks.sumo.start_messages import config_of, held_stderr, start_failure, step_failure
from sumo_attacks.sumo.subscriptions import Subscriptions
from sumo_attacks.sumo.subscriptions import variables as _variables
from sumo_attacks.sumo.versions import check_sumo_versions, import_libsumo

BACKENDS = ("libsumo", "traci")


class SumoSession:
    """A running SUMO simulation, seen through the calls the plug-in needs."""

    def __init__(self, backend: str = "libsumo", gui: bool = False):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if gui and backend != "traci":
            raise ValueError("sumo-gui needs the traci backend")
        self.backend = backend
        self.gui = gui
        self._api: Any = None
        self.raw = None  # libsumo's SWIG module, for the calls its wrappers only pass on (connection.raw_libsumo)
        self._static_m: dict[str, tuple[float, float]] = {}  # vehicle id -> (minGap, length), read once
        self._errors: tuple[type[BaseException], ...] = ()
        self.vtype_of = None  # vType id -> its VTypeInfo (sumo/sumocfg.py) or None, when the input files are known
        self.own_model = OwnModel(self)
        # the leader SUMO's own model follows: where getLeader drops an overlapping one, and on the vehicle's own way
        self._overlap, self.path_leaders = OverlapLeaders(self), PathLeaders(self)  # (sumo/overlap_leaders.py, path_leaders.py)
        # SUMO's own model of a vehicle, asked about any input (sumo/own_model.py): its methods, bound once
        own = self.own_model
        self.follow_speed = own.follow_speed  # (vid, v, gap, leader v, leader id, dt) -> its next speed
        self.dawdle = own.dawdle  # (vid, v, planned v, dt) -> the command dawdled as SUMO would
        self.planning_speed = own.planning_speed  # (vid, v, chain, dt) -> the speed SUMO plans its next link from
        self.held_speed = own.held_speed  # (vid, t, v, dt) -> the speed between action points, or None
        self.own_safe_speed_matches = own.safe_speed_matches  # (vid) -> SUMO's safe speed is follow_speed's
        self.junction_limit = own.junction_limit  # (vid, v, dt, commanded_mps=None) -> (limit or None, foe)
        self.track_approach = own.track_approach  # (vid): the junction state of a step SUMO drove
        self.lane_change_cap = own.lane_change.cap  # (vid, v, planned v, command, dt) -> the lane changer's cap, or None
        self.on_opposite = OppositeDriving(self).on_opposite  # (vid) -> overtaking on the opposite lane (sumo/opposite_lanes.py)
        self._now_s: float | None = None
        # (vehicle id, lane, lane position, allowed speed) of the watched vehicle perceive() read last in this step,
        self._read_now: tuple | None = None  # from its subscriptions (None where they lack one): the controller's next questions
        self._departed = self._arrived = None  # this step's lists, read once
        self._step_length_s: float | None = None
        self._subs = Subscriptions(self)
        self._watched: set[str] = set()  # vehicles the controller perceives (kept until forget)
        self.adopted = False  # True when the simulation was started by someone else (attach)
        self._hand_over = HandOver(self)  # speed mode and speed set and put back (attach: the user's, sumo/hand_over.py)
        self.package_versions: dict[str, str | None] = {}  # the SUMO packages and pyarrow, set by start

    # lifecycle -------------------------------------------------------------------------------
    def start(self, sumo_args: list[str]) -> None:
        from sumolib import checkBinary

        self.package_versions = check_sumo_versions()  # the four SUMO wheels must be one release
        self._config_file = config_of(sumo_args)  # what a step's refusal of the input names
        self._api = import_libsumo() if self.backend == "libsumo" else importlib.import_module(self.backend)
        self._errors = error_types(self._api)
        binary = checkBinary("sumo-gui" if self.gui else "sumo")
        if self.gui:
            # start stepping at once (sumo-gui otherwise waits for its play button) and close at the end
            sumo_args = [*sumo_args, "--start", "true", "--quit-on-end", "true"]
        relays: list = []
        held = None
        try:
            if self.backend == "traci":
                self._api = connect_traci(self._api, [binary, *sumo_args], relays)
            else:
                with held_stderr() as held:  # SUMO's messages while it starts (sumo/start_messages.py)
                    self._api.start([binary, *sumo_args])
        except Exception as exc:  # libsumo raises its own error type when the net or routes are bad
            if self.backend == "libsumo":
                try:
                    with held_stderr():  # what SUMO writes as it closes (its outputs' warnings): not news now
                        self._api.close()
                except Exception:
                    pass
            self._api = None
            said = held.text if held is not None else "".join(relay.text() for relay in relays)
            raise start_failure(first_line(exc), said, sumo_args, gui=self.gui) from exc
        if held is not None:
            held.replay()  # started: SUMO's warnings, as it wrote them
        self.raw = raw_libsumo(self._api)

    def close(self) -> None:
        self._now_s = self._step_length_s = self.raw = None
        if self.adopted:  # the user's simulation: not ours to close
            self._api = None
            return
        if self._api is not None:
            with contextlib.suppress(Exception):  # closing a crashed traci connection raises; nothing is left to save
                self._api.close()
            self._api = None

    def __enter__(self) -> "SumoSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def version(self) -> str:
        return str(self._api.getVersion()[1])

    @property
    def version_or_blank(self) -> str:
        try:
            return self.version
        except Exception:  # a closed or broken connection
            return ""

    def option(self, name: str) -> str:
        """SUMO's option as the simulation runs with it ('' where the connection cannot say: an older SUMO)."""
        try:
            return str(self._api.simulation.getOption(name))
        except Exception:  # noqa: BLE001 - an older SUMO without getOption: the default is assumed
            return ""

    @property
    def mesoscopic(self) -> bool:
        """Whether the simulation runs SUMO's mesoscopic model (--mesosim): queues, no car-following."""
        return is_true(self.option("mesosim"))

    def sublane_resolution_m(self) -> float:
        """SUMO's --lateral-resolution (0: no sublane model)."""
        return float_or(self.option("lateral-resolution"), 0.0)

    # clock ------------------------------------------------------------------------------------
    def step(self) -> None:
        """One SUMO step; the step listeners (the engine) run inside it, after SUMO moved."""
        self._now_s = self._departed = self._arrived = self._read_now = None
        self._subs.new_step()
        try:
            self._api.simulationStep()
        except SimulationError:
            raise
        except Exception as exc:
            raise step_failure(first_line(exc), getattr(self, "_config_file", "")) from exc

    def begin_step(self, time_s: float | None = None) -> None:
        """First thing after each SUMO step: forget the last step's readings (`time_s`: read_clock_s's)."""
        self._departed, self._arrived, self._now_s, self._read_now = None, None, time_s, None
        self.own_model.persons.count_step()  # the persons in the simulation, counted (sumo/person_rules.py)
        self._subs.new_step()
        self._subs.drop_unused(self._watched)  # after new_step: this step's results tell who has left

    def read_clock_s(self) -> float:
        """SUMO's clock read now (time_s keeps one reading per step): is it still the engine's simulation?"""
        return self._api.simulation.getTime()

    @property
    def is_open(self) -> bool:
        """Whether the simulation is still there to talk to, asking SUMO nothing of it: False once the user
        closed it (libsumo's isLoaded(); a traci connection's socket, gone at traci.close())."""
        api = self._api
        if api is None:
            return False
        if self.backend == "libsumo":
            try:
                return bool(api.simulation.isLoaded())
            except Exception:  # noqa: BLE001 - a libsumo without isLoaded: assumed open
                return True
        return getattr(api, "_socket", True) is not None

    def add_listener(self, listener) -> int:
        """Attach a traci StepListener to this connection; returns its id."""
        listener_id = self._api.addStepListener(listener)
        if listener_id is None:
            raise SimulationError("SUMO refused the step listener (not a traci.StepListener)")
        return listener_id

    def remove_listener(self, listener_id: int) -> None:
        try:
            if self._api is not None:
                self._api.removeStepListener(listener_id)
        except Exception:  # a closed traci connection; nothing is left to remove
            pass

    @classmethod
    def adopt(cls, connection) -> "SumoSession":
        """A session on a simulation someone else started: the `traci` module (its current
        connection), a `traci.Connection`, or the `libsumo` module."""
        name = getattr(connection, "__name__", "")
        session = cls("libsumo" if name == "libsumo" else "traci")
        if name == "libsumo":
            session._api = connection
        elif name == "traci":
            try:  # the current connection (traci.switch, traci.start(label=...)), not the one labelled "default"
                session._api = connection.getConnection(connection.getLabel())
            except Exception as exc:
                raise SimulationError(f"traci has no open connection to attach to ({first_line(exc)}): call traci.start first") from exc
        elif hasattr(connection, "simulationStep") and hasattr(connection, "vehicle") and hasattr(connection, "addStepListener"):
            session._api = connection
        else:
            raise ConfigError("attach", "conn", "expected the traci module, a traci.Connection or the libsumo module, "
                                                f"got {connection!r:.60}")
        session._errors = error_types(connection if name else __import__("traci"))
        if not session.is_open:  # libsumo before start or after close, a closed traci.Connection
            raise SimulationError("nothing to attach to: " + ("libsumo has no simulation loaded" if name == "libsumo" else
                                  "the traci connection is closed") + f"; start SUMO first ({name or 'traci'}.start)")
        session.raw = raw_libsumo(session._api)
        session.adopted = True
        return session

    def collisions_now(self) -> list[tuple[float, str, str, str]]:
        """SUMO's collisions of this step: (time_s, collider, victim, type). The time is the step's
        start, as SUMO's --collision-output writes it (the collision happened moving from there)."""
        found = self._api.simulation.getCollisions()
        if not found:
            return []
        t = round(self.time_s - self.step_length_s, 3)  # SUMO keeps whole milliseconds
        return [(t, c.collider, c.victim, c.type) for c in found]

    @property
    def time_s(self) -> float:
        if self._now_s is None:  # read once per step: the controller asks for it per vehicle
            self._now_s = self._api.simulation.getTime()
        return self._now_s

    @property
    def step_length_s(self) -> float:
        if self._step_length_s is None:
            self._step_length_s = self._api.simulation.getDeltaT()
        return self._step_length_s

    def expected_vehicles(self) -> int:
        return self._api.simulation.getMinExpectedNumber()

    # reading ----------------------------------------------------------------------------------
    def vehicle_ids(self) -> tuple[str, ...]:
        return tuple(self._api.vehicle.getIDList())

    def departed_ids(self) -> tuple[str, ...]:
        if self._departed is None:  # read once per step: the controller and the fleet's recording ask
            self._departed = tuple(self._api.simulation.getDepartedIDList())
        return self._departed

    def arrived_ids(self) -> tuple[str, ...]:
        if self._arrived is None:
            self._arrived = tuple(self._api.simulation.getArrivedIDList())
        return self._arrived

    def vehicle_type(self, vehicle_id: str) -> str:
        return self._api.vehicle.getTypeID(vehicle_id)

    def idm_parameters(self, vehicle_id: str) -> dict[str, float]:
        """The vType's car-following parameters, read from SUMO (whatever its model)."""
        v = self._api.vehicle
        return {
            "accel_mps2": v.getAccel(vehicle_id),
            "decel_mps2": v.getDecel(vehicle_id),
            "emergency_decel_mps2": v.getEmergencyDecel(vehicle_id),
            "min_gap_m": v.getMinGap(vehicle_id),
            "tau_s": v.getTau(vehicle_id),
            "max_speed_mps": v.getMaxSpeed(vehicle_id),
            "delta": float_or(v.getParameter(vehicle_id, "carFollowModel.delta"), math.nan),
        }

    def speed_mps(self, vehicle_id: str) -> float:
        return self._api.vehicle.getSpeed(vehicle_id)

    def kinematics(self, vehicle_id: str) -> tuple[float, float, float, float]:
        """(x m, y m, angle deg: SUMO's, 0 north and clockwise, acceleration m/s^2) of one vehicle
        (the V2X message logs, sumo_attacks/run/messages.py)."""
        v = self._api.vehicle
        x, y = v.getPosition(vehicle_id)
        return x, y, v.getAngle(vehicle_id), v.getAcceleration(vehicle_id)

    def _static(self, vehicle_id: str) -> tuple[float, float]:
        """(minGap, length) of a vehicle, m."""
        found = self._static_m.get(vehicle_id)
        if found is None:
            v = self._api.vehicle
            found = self._static_m[vehicle_id] = (v.getMinGap(vehicle_id), v.getLength(vehicle_id))
        return found

    def min_gap_m(self, vehicle_id: str) -> float:
        return self._static(vehicle_id)[0]

    # subscriptions (sumo/subscriptions.py) ------------------------------------------------------
    def keep_subscribed(self, vehicle_id: str, variables: frozenset[int], lookahead_m: float) -> None:
        """Subscribe a vehicle to `variables` until it leaves (the fleet's recording, sumo/fleet.py)."""
        self._subs.keep(vehicle_id, variables, lookahead_m)

    def let_go(self, vehicle_id: str) -> None:
        self._subs.let_go(vehicle_id)

    def kept_values(self, pick) -> tuple[tuple[str, ...], list]:
        """(ids, pick(this step's results) of each) of every kept vehicle still in the simulation, by id as a
        string (Subscriptions.kept_values)."""
        return self._subs.kept_values(pick)

    def watch(self, vehicle_id: str, lookahead_m: float) -> None:
        """Subscribe one attacked vehicle: its speed, its lane's allowed speed, its leader, and its lane
        and position on it (the junction rules, sumo/own_model.py)."""
        if vehicle_id in self._watched and vehicle_id in self._subs.subscribed:
            return  # subscribed when first watched (a subscription only grows until the vehicle is forgotten)
        self._watched.add(vehicle_id)
        try:
            self._subs.subscribe(vehicle_id, _variables().watched, lookahead_m)
        except self._errors:  # the vehicle is no longer in the simulation; perceive() reports None
            self._watched.discard(vehicle_id)
            self._subs.subscribed.pop(vehicle_id, None)

    def _results_now(self, vehicle_id: str) -> dict | None:
        """This step's subscription results of a watched vehicle (None when it is not watched; {} when gone)."""
        return self._subs.results_of(vehicle_id) if vehicle_id in self._watched else None

    def lane_id(self, vehicle_id: str) -> str:
        """The vehicle's current lane, from the subscription of a watched vehicle (else asked)."""
        read = self._read_now
        if read is not None and read[0] == vehicle_id and read[1] is not None:
            return read[1]  # perceive's reading of it in this step
        results = self._results_now(vehicle_id)
        lane = results.get(_variables().lane) if results else None
        return lane if lane is not None else self._api.vehicle.getLaneID(vehicle_id)

    def off_road(self, vehicle_id: str) -> bool:
        """Whether the vehicle is parked off the road (a parking area, a <stop parking="true">): it is
        on no lane, SUMO holds it, and it has no one to follow."""
        read = self._read_now
        if read is not None and read[0] == vehicle_id and read[1] is not None:
            return read[1] == ""  # perceive's reading of it in this step
        return self.lane_id(vehicle_id) == ""

    def lane_and_position(self, vehicle_id: str) -> tuple[str, float]:
        """(lane_id, position_m) of a vehicle in one reading of its subscription (the junction rules)."""
        read = self._read_now
        if read is not None and read[0] == vehicle_id and read[1] is not None and read[2] is not None:
            return read[1], read[2]  # perceive's reading of it in this step
        results = self._results_now(vehicle_id)
        if results:
            variables = _variables()
            lane, pos = results.get(variables.lane), results.get(variables.lane_position)
            if lane is not None and pos is not None:
                return lane, pos
        return self.lane_id(vehicle_id), self.position_m(vehicle_id)

    def speed_cap_mps(self, vehicle_id: str) -> float | None:
        """SUMO's cap on the vehicle's desired speed: its allowed speed on its lane as SUMO reports it
        (the lane's limit for its vClass times its speedFactor, at most its vType's maxSpeed: TraCI's
        allowed speed already holds both: tests/test_randomness_fidelity_sumo.py), from the subscription of a
        watched vehicle; None when it is not watched or gone."""
        read = self._read_now
        if read is not None and read[0] == vehicle_id:
            return read[3]  # perceive's reading of it in this step
        results = self._results_now(vehicle_id)
        return results.get(_variables().allowed_speed) if results else None

    # The true leader chain of one vehicle, `vehicles_ahead` deep, as SUMO's own model follows it:
    # perceive(vehicle_id, vehicles_ahead, lookahead_m) -> Perception | None (sumo/leader_chain.py)
    perceive = _read_chain

    def leader_state(self, vehicle_id: str, lookahead_m: float) -> tuple[float, float, float, float] | None:
        """perceive(vehicle_id, 1, lookahead_m) as plain numbers, for readers of every step (the
        detection's clean vehicles): (time s, speed m/s, gap m, leader speed m/s); without a leader
        in range the gap is inf, and the leader speed is the vehicle's own when the chain has no second
        vehicle (no leader, the vehicle is its own, or the leader left in this step). None when the
        vehicle has left."""
        variables = _variables()
        results = self._subs.results(vehicle_id, variables.with_leader, lookahead_m)  # not watch(): no lane variables
        if results is None:
            return None
        speed = results[variables.speed]
        found = self._overlap.corrected(vehicle_id, results.get(variables.leader), results)
        if not found or not found[0]:  # SUMO's (id, gap) has no id: no leader in range
            return self.time_s, speed, math.inf, speed
        leader = found[0]
        gap = found[1] + self._static(vehicle_id)[0]  # SUMO's gap minus the follower's minGap, bumper to bumper
        ahead = None if leader == vehicle_id else self._subs.results(leader, variables.speed_only, lookahead_m)
        return self.time_s, speed, gap, speed if ahead is None else ahead[variables.speed]

    def target_parameter(self, vehicle_id: str, key: str) -> str:
        """The vehicle's SUMO parameter `key` (`<param key=... value=...>`), else its vType's, else ''."""
        v = self._api.vehicle
        value = v.getParameter(vehicle_id, key)
        if not value:
            value = self._api.vehicletype.getParameter(v.getTypeID(vehicle_id), key)
        return value

    # commanding -------------------------------------------------------------------------------
    def position_m(self, vehicle_id: str) -> float:
        """The vehicle's position on its current lane (jamming areas on the platoon road, the junction
        rules), from the subscription of a watched vehicle (else asked)."""
        read = self._read_now
        if read is not None and read[0] == vehicle_id and read[2] is not None:
            return read[2]  # perceive's reading of it in this step
        results = self._results_now(vehicle_id)
        pos = results.get(_variables().lane_position) if results else None
        return pos if pos is not None else self._api.vehicle.getLanePosition(vehicle_id)

    def take_over(self, vehicle_id: str, speed_mode: int) -> None:
        """Set the attack's speed mode (attach: the user's own kept to put back, sumo/hand_over.py)."""
        self._hand_over.take_over(vehicle_id, speed_mode)

    def command_speed(self, vehicle_id: str, speed_mps: float) -> None:
        """Takes effect in the next step, like SUMO's own car-following update."""
        raw = self.raw
        if raw is not None:
            raw.vehicle_setSpeed(vehicle_id, speed_mps)  # vehicle.setSpeed without its wrapper
        else:
            self._api.vehicle.setSpeed(vehicle_id, speed_mps)

    def release(self, vehicle_id: str) -> None:
        """Hand a vehicle back to SUMO's own model: setSpeed(-1) and the default speed mode (attach: the
        user's latest speed mode, sumo/hand_over.py)."""
        self._hand_over.release(vehicle_id)

    def release_if_present(self, vehicle_id: str) -> bool:
        """release() a vehicle that may have left the simulation; False when it had."""
        try:
            self.release(vehicle_id)
            return True
        except self._errors:
            return False

    def forget(self, vehicle_id: str, left: bool = False) -> None:
        """Drop what is kept about a vehicle (it `left` the simulation, or the controller no longer reads
        it). A vehicle that left is not unsubscribed (Subscriptions.forget_left)."""
        self._static_m.pop(vehicle_id, None)
        self._hand_over.forget(vehicle_id)
        self.own_model.forget(vehicle_id)
        self._overlap.forget(vehicle_id)
        self._watched.discard(vehicle_id)
        if self._read_now is not None and self._read_now[0] == vehicle_id:
            self._read_now = None
        if vehicle_id not in self._subs.kept_set:
            (self._subs.forget_left if left else self._subs.unsubscribe)(vehicle_id)
