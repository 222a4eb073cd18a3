"""The one door to SUMO: start, step, read, command and close one simulation.

The backend is an argument, not an import-time switch: "libsumo" (default, in-process, one
simulation per process) or "traci" (a sumo or sumo-gui process over a socket). Nothing here is
imported or started before `SumoSession.start`. Everything else in the package receives plain
data from this class and never touches libsumo/traci itself.
"""

from __future__ import annotations

import importlib
import math
from typing import Any

from sumo_attacks.errors import SimulationError
from sumo_attacks.perception import Perception, VehicleState

BACKENDS = ("libsumo", "traci")
DEFAULT_SPEED_MODE = 31  # SUMO's default: all safety checks on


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
        self._min_gap_m: dict[str, float] = {}
        self._length_m: dict[str, float] = {}
        self._errors: tuple[type[BaseException], ...] = ()

    # lifecycle -------------------------------------------------------------------------------
    def start(self, sumo_args: list[str]) -> None:
        from sumolib import checkBinary

        self._api = importlib.import_module(self.backend)
        self._errors = tuple(
            e for e in (getattr(self._api, "TraCIException", None), getattr(getattr(self._api, "exceptions", None), "FatalTraCIError", None)) if e
        )
        binary = checkBinary("sumo-gui" if self.gui else "sumo")
        try:
            self._api.start([binary, *sumo_args])
        except Exception as exc:  # libsumo raises its own error type when the net or routes are bad
            self._api = None
            raise SimulationError(f"SUMO could not start: {_first_line(exc)}") from exc

    def close(self) -> None:
        if self._api is not None:
            try:
                self._api.close()
            except Exception:  # closing a crashed traci connection raises; nothing is left to save
                pass
            self._api = None

    def __enter__(self) -> "SumoSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def version(self) -> str:
        return str(self._api.getVersion()[1])

    # clock ------------------------------------------------------------------------------------
    def step(self) -> None:
        try:
            self._api.simulationStep()
        except Exception as exc:
            raise SimulationError(f"SUMO failed during a step: {_first_line(exc)}") from exc

    @property
    def time_s(self) -> float:
        return self._api.simulation.getTime()

    @property
    def step_length_s(self) -> float:
        return self._api.simulation.getDeltaT()

    def expected_vehicles(self) -> int:
        return self._api.simulation.getMinExpectedNumber()

    # reading ----------------------------------------------------------------------------------
    def vehicle_ids(self) -> tuple[str, ...]:
        return tuple(self._api.vehicle.getIDList())

    def departed_ids(self) -> tuple[str, ...]:
        return tuple(self._api.simulation.getDepartedIDList())

    def arrived_ids(self) -> tuple[str, ...]:
        return tuple(self._api.simulation.getArrivedIDList())

    def has_vehicle(self, vehicle_id: str) -> bool:
        return vehicle_id in self._api.vehicle.getIDList()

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
            "delta": _float_or(v.getParameter(vehicle_id, "carFollowModel.delta"), math.nan),
        }

    def speed_mps(self, vehicle_id: str) -> float:
        return self._api.vehicle.getSpeed(vehicle_id)

    def _static(self, vehicle_id: str) -> tuple[float, float]:
        if vehicle_id not in self._min_gap_m:
            self._min_gap_m[vehicle_id] = self._api.vehicle.getMinGap(vehicle_id)
            self._length_m[vehicle_id] = self._api.vehicle.getLength(vehicle_id)
        return self._min_gap_m[vehicle_id], self._length_m[vehicle_id]

    def leader(self, vehicle_id: str, lookahead_m: float) -> tuple[str, float] | None:
        """(leader id, bumper-to-bumper gap in m) or None when SUMO sees no leader within lookahead.

        SUMO's getLeader reports the gap minus the follower's minGap; it is added back here.
        """
        found = self._api.vehicle.getLeader(vehicle_id, lookahead_m)
        if not found or not found[0]:
            return None
        min_gap, _ = self._static(vehicle_id)
        return found[0], found[1] + min_gap

    def perceive(self, vehicle_id: str, vehicles_ahead: int, lookahead_m: float) -> Perception:
        """The true leader chain of one vehicle, `vehicles_ahead` deep, as SUMO reports it."""
        chain = []
        current = vehicle_id
        seen = {vehicle_id}
        for _ in range(vehicles_ahead + 1):
            found = self.leader(current, lookahead_m)
            _, length = self._static(current)
            gap = found[1] if found else math.inf
            chain.append(VehicleState(current, self._api.vehicle.getSpeed(current), gap, length))
            if found is None or found[0] in seen:
                break  # no leader, or the chain went once around a loop
            current = found[0]
            seen.add(current)
        return Perception(self.time_s, tuple(chain))

    def collisions(self) -> list[tuple[str, str, str]]:
        return [(c.collider, c.victim, c.type) for c in self._api.simulation.getCollisions()]

    # commanding -------------------------------------------------------------------------------
    def take_over(self, vehicle_id: str, speed_mode: int) -> None:
        self._api.vehicle.setSpeedMode(vehicle_id, speed_mode)

    def command_speed(self, vehicle_id: str, speed_mps: float) -> None:
        """Takes effect in the next step, like SUMO's own car-following update."""
        self._api.vehicle.setSpeed(vehicle_id, speed_mps)

    def release(self, vehicle_id: str) -> None:
        """Hand a vehicle back to SUMO's own model with the default speed mode."""
        self._api.vehicle.setSpeed(vehicle_id, -1)
        self._api.vehicle.setSpeedMode(vehicle_id, DEFAULT_SPEED_MODE)

    def forget(self, vehicle_id: str) -> None:
        self._min_gap_m.pop(vehicle_id, None)
        self._length_m.pop(vehicle_id, None)


def _float_or(text: str, default: float) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return default


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]
