"""The CACC platoon: its scenario file section `[platoon]`, the source that runs it, its metrics.

A leader follows a sinusoidal speed profile v_0(t) = v_mean + A sin(2 pi t / T) (commanded each
step with setSpeed, SUMO's safety checks on) on a straight road; N followers run SUMO's own
`carFollowModel="CACC"`, except the attacked ones during the window, which the attack controller
drives with the same law (sumo_attacks/core/cacc.py) on the corrupted V2V data, falling back to
ACC on their own sensor when `fallback` is on. Vehicle ids: `leader`, then 1..N from the front.

Metrics (platoon.csv, one row per follower): the spacing error e_i = s_i - minGap - h v_i
(s_i bumper to bumper), its peak |e_i| over the attack window and after it, the amplification
max|e_i| / max|e_{i-1}| along the platoon (string stable when <= 1), the peak deceleration, and
the vehicle's first collision time.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sumo_attacks.attacks import build_attack
from sumo_attacks.core.cacc import CaccParams
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import Phase
from sumo_attacks.run.cacc_control import CaccControl
from sumo_attacks.run.fallback_cost import FallbackCost
from sumo_attacks.run.metrics import metrics_from_fcd
from sumo_attacks.sumo.platoon_road import LEADER_ID, PlatoonLayout, platoon_routes_xml, write_straight_net

PLATOON_COLUMNS = ("vehicle", "position", "peak_spacing_error_during_m", "peak_spacing_error_after_m",
                   "amplification", "peak_decel_mps2", "first_collision_s")

_PLATOON_KEYS: dict[str, float | int | bool] = {
    "followers": 8, "road_length_m": 5000.0, "lane_speed_mps": 40.0, "initial_speed_mps": 20.0,
    "leader_mean_speed_mps": 20.0, "leader_amplitude_mps": 5.0, "leader_period_s": 20.0,
    "headway_s": 0.6, "min_gap_m": 2.5, "accel_mps2": 2.6, "decel_mps2": 4.5, "emergency_decel_mps2": 9.0,
    "leader_accel_feedforward": 0.0, "fallback": False, "fallback_time_gap_s": 1.5, "fallback_ramp_s": 6.0, "clear_s": 2.0,
    "speed_tolerance_mps": 1.0, "gap_tolerance_m": 2.0,
}
_SIM_KEYS = {"duration_s": 120.0, "step_length_s": 0.1, "seed": 42, "speed_mode": 0, "lookahead_m": 250.0}


@dataclass(frozen=True)
class PlatoonAttack:
    name: str
    targets: tuple[str, ...]
    window_s: tuple[float, float]
    params: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class PlatoonSimulation:
    duration_s: float
    step_length_s: float
    seed: int
    speed_mode: int
    lookahead_m: float
    emergency_decel_mps2: float


@dataclass(frozen=True)
class PlatoonScenario:
    name: str
    description: str
    source: str
    platoon: dict  # the checked [platoon] table
    attack: PlatoonAttack
    simulation: PlatoonSimulation
    phases: tuple  # sumo_attacks.run.scenario.Phase
    raw: dict = field(repr=False, compare=False, default_factory=dict)
    follow_model: str = "cacc"

    def to_dict(self) -> dict:
        return copy.deepcopy(self.raw)

    @property
    def cacc(self) -> CaccParams:
        p = self.platoon
        return CaccParams(headway_s=p["headway_s"], min_gap_m=p["min_gap_m"], accel_mps2=p["accel_mps2"],
                          decel_mps2=p["decel_mps2"], emergency_decel_mps2=p["emergency_decel_mps2"],
                          max_speed_mps=p["lane_speed_mps"], leader_accel_feedforward=p["leader_accel_feedforward"])

    def leader_speed_mps(self, time_s: float) -> float:
        p = self.platoon
        return p["leader_mean_speed_mps"] + p["leader_amplitude_mps"] * math.sin(2.0 * math.pi * time_s / p["leader_period_s"])


def _typed(value: Any, default: Any, source: str, path: str) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(source, path, f"expected true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(source, path, f"expected a whole number, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(source, path, f"expected a number, got {value!r}")
    return float(value)


def _table(data: dict, name: str, defaults: dict, source: str, positive: tuple[str, ...] = ()) -> dict:
    table = data.get(name, {})
    if not isinstance(table, dict):
        raise ConfigError(source, name, "expected a table")
    out = {}
    for key in table:
        if key not in defaults:
            raise ConfigError(source, f"{name}.{key}", f"unknown key (expected one of {', '.join(defaults)})")
    for key, default in defaults.items():
        out[key] = _typed(table.get(key, default), default, source, f"{name}.{key}")
        if key in positive and out[key] <= 0:
            raise ConfigError(source, f"{name}.{key}", f"expected a value > 0, got {out[key]!r}")
    return out


def validate_platoon(data: dict, source: str) -> PlatoonScenario:
    """Check a platoon scenario dict whole and freeze it (ConfigError naming the file and field)."""
    for section in data:
        if section not in ("scenario", "platoon", "attack", "simulation", "phases"):
            raise ConfigError(source, section, "unknown section (expected scenario, platoon, attack, simulation, phases)")
    head = data.get("scenario", {})
    if not isinstance(head, dict) or not isinstance(head.get("name"), str):
        raise ConfigError(source, "scenario.name", "expected a name")
    platoon = _table(data, "platoon", _PLATOON_KEYS, source, positive=(
        "followers", "road_length_m", "lane_speed_mps", "leader_period_s", "headway_s", "accel_mps2", "decel_mps2",
        "emergency_decel_mps2", "fallback_time_gap_s"))
    if platoon["fallback_ramp_s"] < 0:
        raise ConfigError(source, "platoon.fallback_ramp_s", f"expected a value >= 0, got {platoon['fallback_ramp_s']!r}")
    if platoon["followers"] > 100:
        raise ConfigError(source, "platoon.followers", f"expected at most 100, got {platoon['followers']}")
    if platoon["leader_mean_speed_mps"] + abs(platoon["leader_amplitude_mps"]) > platoon["lane_speed_mps"]:
        raise ConfigError(source, "platoon.leader_amplitude_mps", "the leader's profile exceeds lane_speed_mps")
    sim = _table(data, "simulation", _SIM_KEYS, source, positive=("duration_s", "step_length_s", "lookahead_m"))
    attack = data.get("attack", {})
    if not isinstance(attack, dict):
        raise ConfigError(source, "attack", "expected a table")
    for key in attack:
        if key not in ("name", "targets", "window_s", "params"):
            raise ConfigError(source, f"attack.{key}", "unknown key (expected name, targets, window_s, params)")
    name = attack.get("name", "none")
    if not isinstance(name, str):
        raise ConfigError(source, "attack.name", f"expected a string, got {name!r}")
    targets = attack.get("targets", [])
    n = platoon["followers"]
    if not isinstance(targets, list) or not all(isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= n for k in targets):
        raise ConfigError(source, "attack.targets", f"expected a list of follower numbers 1..{n}, got {targets!r}")
    if len(set(targets)) != len(targets):
        raise ConfigError(source, "attack.targets", "a follower is listed twice")
    window = _interval(attack.get("window_s", [60.0, 90.0]), source, "attack.window_s", sim["duration_s"])
    params = attack.get("params", {})
    if not isinstance(params, dict):
        raise ConfigError(source, "attack.params", "expected a table")
    phases_table = data.get("phases", {"pre": [0.0, window[0]], "during": list(window), "post": [window[1], sim["duration_s"]]})
    if not isinstance(phases_table, dict):
        raise ConfigError(source, "phases", "expected a table")
    phases = tuple(sorted((Phase(k, *_interval(v, source, f"phases.{k}", sim["duration_s"])) for k, v in phases_table.items()),
                          key=lambda ph: (ph.start_s, ph.end_s, ph.name)))  # run.json sorts its keys
    if name != "none" or params:
        try:
            build_attack(name, params)
        except ConfigError as exc:
            raise ConfigError(source, f"attack.{exc.field}" if exc.field != "attack" else "attack.name", exc.problem) from None
    raw = copy.deepcopy(data)
    return PlatoonScenario(
        name=head["name"], description=str(head.get("description", "")), source=source, platoon=platoon,
        attack=PlatoonAttack(name, tuple(str(k) for k in targets), window, tuple(sorted(params.items()))),
        simulation=PlatoonSimulation(sim["duration_s"], round(sim["step_length_s"], 3), sim["seed"], sim["speed_mode"],
                                     sim["lookahead_m"], platoon["emergency_decel_mps2"]),
        phases=phases, raw=raw,
    )


def _interval(value: Any, source: str, path: str, duration_s: float) -> tuple[float, float]:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
        raise ConfigError(source, path, f"expected [start_s, end_s], got {value!r}")
    a, b = float(value[0]), float(value[1])
    if not 0 <= a < b <= duration_s:
        raise ConfigError(source, path, f"expected 0 <= start < end <= duration_s ({duration_s:g}), got {value!r}")
    return a, b


# ------------------------------------------------------------------------------------- metrics

def platoon_rows(fcd: Path, scenario: PlatoonScenario, collisions) -> list[dict]:
    """One row per follower (PLATOON_COLUMNS) from SUMO's FCD and the run's collisions."""
    from sumo_attacks.sumo.fcd import iter_fcd  # lazy: loads lxml

    p = scenario.platoon
    start, end = scenario.attack.window_s
    ids = [str(k) for k in range(1, p["followers"] + 1)]
    during = dict.fromkeys(ids, 0.0)
    after = dict.fromkeys(ids, 0.0)
    decel = dict.fromkeys(ids, 0.0)
    last: dict[str, tuple[float, float]] = {}
    for s in iter_fcd(fcd):
        vid = s.vehicle_id
        if vid not in during:
            continue
        if vid in last:
            t0, v0 = last[vid]
            if s.time_s > t0:
                decel[vid] = max(decel[vid], (v0 - s.speed_mps) / (s.time_s - t0))
        last[vid] = (s.time_s, s.speed_mps)
        if s.gap_m is None:
            continue
        error = abs(s.gap_m - p["min_gap_m"] - p["headway_s"] * s.speed_mps)
        if start <= s.time_s < end:
            during[vid] = max(during[vid], error)
        elif s.time_s >= end:
            after[vid] = max(after[vid], error)
    first: dict[str, float] = {}
    for c in collisions:
        for vid in (c.collider, c.victim):
            first.setdefault(vid, c.time_s)
    rows = []
    for k, vid in enumerate(ids, start=1):
        ahead = during[ids[k - 2]] if k > 1 else None
        rows.append({
            "vehicle": vid, "position": k,
            "peak_spacing_error_during_m": round(during[vid], 4), "peak_spacing_error_after_m": round(after[vid], 4),
            "amplification": round(during[vid] / ahead, 4) if ahead else "",
            "peak_decel_mps2": round(decel[vid], 4), "first_collision_s": first.get(vid, ""),
        })
    return rows


# ------------------------------------------------------------------------------------- the source

class LeaderProfile:
    """Step observer: commands the platoon leader's sinusoidal speed each step; writes platoon.csv at the end."""

    def __init__(self, scenario: PlatoonScenario):
        self.scenario = scenario
        self.rows: list[dict] = []

    def after_step(self, session) -> None:
        if LEADER_ID in self._present(session):
            session.command_speed(LEADER_ID, self.scenario.leader_speed_mps(session.time_s + session.step_length_s))

    def _present(self, session):
        for vid in session.departed_ids():
            self._seen = getattr(self, "_seen", set()) | {vid}
        for vid in session.arrived_ids():
            self._seen = getattr(self, "_seen", set()) - {vid}
        return getattr(self, "_seen", set())

    def describe(self) -> dict:
        p = self.scenario.platoon
        return {"controller": "platoon-leader", "profile": "v_mean + A sin(2 pi t / T)",
                "v_mean_mps": p["leader_mean_speed_mps"], "amplitude_mps": p["leader_amplitude_mps"],
                "period_s": p["leader_period_s"]}

    def finish(self, out_dir: Path, first, collisions) -> None:
        from sumo_attacks.run.outputs import csv_text, write_text_atomic  # lazy: loads lxml

        write_text_atomic(Path(out_dir) / "platoon.csv", csv_text(PLATOON_COLUMNS, self.rows))


class PlatoonSource:
    """The `[platoon]` scenario: a straight road generated into the work folder, CACC vehicles on it."""

    def __init__(self, config):
        self.config = config
        self.scenario: PlatoonScenario = config.scenario
        self.leader = LeaderProfile(self.scenario)

    def check(self) -> None:
        pass  # validated whole when it was made

    def _fcd_name(self) -> str:
        # the platoon writes its FCD as XML whatever --fcd-format says (platoon_rows reads positions
        # from it); --fcd gzip has SUMO write it gzipped (lxml reads it as it is), --fcd drop keeps none
        return "fcd.xml.gz" if self.config.fcd == "gzip" else "fcd.xml"

    def prepare(self, work: Path):
        from sumo_attacks.run.source_base import COLLISION_OPTIONS, Prepared, fcd_options  # lazy: loads lxml

        sc, p, sim = self.scenario, self.scenario.platoon, self.scenario.simulation
        net = write_straight_net(p["road_length_m"], p["lane_speed_mps"], work / "road.net.xml")
        layout = PlatoonLayout(p["road_length_m"], p["lane_speed_mps"], p["followers"], p["initial_speed_mps"], sc.cacc)
        routes = work / "platoon.rou.xml"
        routes.write_text(platoon_routes_xml(layout), encoding="utf-8")
        args = [
            "--net-file", str(net), "--route-files", str(routes),
            "--step-length", f"{sim.step_length_s:.3f}", "--end", f"{sim.duration_s:.3f}", "--seed", str(sim.seed),
            "--default.speeddev", "0", *COLLISION_OPTIONS, "--collision-output", str(work / "collisions.xml"),
            "--log", str(work / "sumo.log"), "--error-log", str(work / "sumo.log"), "--no-warnings", "true",
            "--no-step-log", "true", "--duration-log.disable", "true",
            "--precision", "4",  # FCD speeds to 0.1 mm/s: the peak deceleration is read from speed differences
        ]
        fcd = work / self._fcd_name()
        args += fcd_options(fcd, sim.lookahead_m)
        cacc = CaccControl(sc.cacc, desired_speed_mps=p["lane_speed_mps"], fallback=p["fallback"],
                           fallback_time_gap_s=p["fallback_time_gap_s"], fallback_ramp_s=p["fallback_ramp_s"],
                           clear_s=p["clear_s"],
                           speed_tolerance_mps=p["speed_tolerance_mps"], gap_tolerance_m=p["gap_tolerance_m"])
        self.cacc = cacc
        end = sim.duration_s - 1e-9
        from sumo_attacks.run.severity import SeverityObserver

        # severity as for the ring (run/severity.py, onset at the window's start); a falsified
        # leader acceleration that the law feeds forward is a deviation too
        onset = sc.attack.window_s[0] if sc.attack.name != "none" else None
        outcome: list = [SeverityObserver(fcd_file=fcd, collisions_file=work / "collisions.xml",
                                          onset_s=onset, deviated_by=cacc.accel_deviated)]
        self.fallback_cost = None
        if p["fallback"]:
            self.fallback_cost = FallbackCost(sc)
            outcome.append(self.fallback_cost)
        return Prepared(
            sumo_args=args, finished=lambda session: session.time_s >= end, collisions_file=work / "collisions.xml",
            observers=[self.leader, *outcome],
            engine_options={"targets": sc.attack.targets, "emergency_decel_mps2": sim.emergency_decel_mps2, "cacc": cacc,
                            "idm_for": _no_idm},
        )

    def measure(self, work: Path, engine, step_length_s: float, last_time_s: float, first):
        from sumo_attacks.run.source_base import Measured  # lazy: loads lxml
        from sumo_attacks.sumo.fcd import read_collisions

        collisions_file = work / "collisions.xml"
        collisions = read_collisions(collisions_file) if collisions_file.is_file() else []
        fcd = work / self._fcd_name()
        self.leader.rows = platoon_rows(fcd, self.scenario, collisions)
        metrics = metrics_from_fcd(fcd, self.scenario.phases, first_collision_s=first)
        if getattr(self, "fallback_cost", None) is not None:
            switches = {vid: f.switches for vid, f in self.cacc._state.items()}
            self.fallback_cost.measure(fcd, switches, step_length_s)
        kept = fcd.name if self.config.fcd != "drop" and fcd.is_file() else None
        return Measured(metrics, [], tuple(self.scenario.attack.targets), fcd_file=kept)

    def describe(self, engine, prepared, step_length_s: float, last_time_s: float) -> dict:
        sc = self.scenario
        fallback = self.cacc._state if hasattr(self, "cacc") else {}
        return {
            "scenario": sc.name, "scenario_file": sc.source, "config": sc.to_dict(), "seed": sc.simulation.seed,
            "step_length_s": step_length_s, "follow_model": "cacc", "attacked": list(sc.attack.targets),
            "window_s": list(sc.attack.window_s),
            "fallback_switches": {vid: [[round(t, 3), m] for t, m in f.switches] for vid, f in sorted(fallback.items())},
        }


def _no_idm(vid: str):
    raise ConfigError("platoon", "follow_model", "the platoon's vehicles follow the CACC law, not the IDM")
