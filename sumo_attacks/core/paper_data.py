"""The seed paper's published numbers (data/paper_results.toml) as plain dicts and dataclasses.

Keys use the project's vocabulary: scenarios "I".."IV", powertrains "ev"/"ice", phases
"pre"/"during"/"post" and the metrics.csv column names (v_avg_mps, vsd_mean_mps, ssd_mean_m,
thw_mean_s). A value the paper prints as '---' is None.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.tomlio import load_toml_text

RESULTS_FILE = "paper_results.toml"

SCENARIOS = ("I", "II", "III", "IV")
POWERTRAINS = ("ev", "ice")
PHASES = ("pre", "during", "post")
METRICS = ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s")
ATTACKS = ("dpda", "pa", "fa", "ba", "ava", "ma")
RISK_CLASSES = ("low", "variable", "high")
RISK_COLUMNS = (
    "higher_average_speed",
    "greater_velocity_stability",
    "more_cohesive_platoon",
    "shorter_time_to_collision",
    "post_attack_recovery",
)
RISK_MARKS = ("yes", "no", "no-collision", "not-evaluable")
MISSING = "---"

BaselineKey = tuple[str, str, str, str]  # (scenario, powertrain, phase, metric)
AttackKey = tuple[str, str, str, str, str]  # (attack, scenario, powertrain, phase, metric)


@dataclass(frozen=True)
class CollisionTime:
    """A first-collision time the paper states in its text."""

    attack: str
    scenario: str
    powertrain: str
    time_s: float
    params: dict = field(default_factory=dict, hash=False, compare=True)


@dataclass(frozen=True)
class RiskRow:
    """One row of the risk classification table: the class and each column's [EV, ICE] mark."""

    attack: str
    risk_class: str
    marks: dict  # (column, powertrain) -> one of RISK_MARKS


def scenario_label(name: str) -> str:
    """'paper-IV' or 'IV' -> 'IV'."""
    label = name[len("paper-"):] if name.startswith("paper-") else name
    if label not in SCENARIOS:
        raise ConfigError(RESULTS_FILE, "scenario", f"unknown paper scenario {name!r}")
    return label


@lru_cache(maxsize=1)
def _raw() -> dict:
    text = resources.files("sumo_attacks.data").joinpath(RESULTS_FILE).read_text(encoding="utf-8")
    return load_toml_text(text, RESULTS_FILE)


def _value(raw: object, where: str) -> float | None:
    if raw == MISSING:
        return None
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ConfigError(RESULTS_FILE, where, f"expected a number or {MISSING!r}, got {raw!r}")
    return float(raw)


def _phase_metrics(block: dict, where: str) -> dict[tuple[str, str], float | None]:
    out: dict[tuple[str, str], float | None] = {}
    for metric in METRICS:
        values = block.get(metric)
        if not isinstance(values, list) or len(values) != len(PHASES):
            raise ConfigError(RESULTS_FILE, f"{where}.{metric}", "expected [pre, during, post]")
        for phase, raw in zip(PHASES, values):
            out[(phase, metric)] = _value(raw, f"{where}.{metric}")
    return out


def baseline_table() -> dict[BaselineKey, float]:
    """The no-attack table: (scenario, powertrain, phase, metric) -> value."""
    table: dict[BaselineKey, float] = {}
    for scenario in SCENARIOS:
        for powertrain in POWERTRAINS:
            where = f"baseline.{scenario}.{powertrain}"
            block = _raw()["baseline"][scenario][powertrain]
            for (phase, metric), value in _phase_metrics(block, where).items():
                if value is None:
                    raise ConfigError(RESULTS_FILE, where, "the baseline table has no '---'")
                table[(scenario, powertrain, phase, metric)] = value
    return table


def baseline(scenario: str, powertrain: str, phase: str, metric: str) -> float:
    """One cell of the baseline table; scenario may be 'IV' or 'paper-IV'."""
    return baseline_table()[(scenario_label(scenario), powertrain, phase, metric)]


def attack_table() -> dict[AttackKey, float | None]:
    """The six-attack table: (attack, scenario, powertrain, phase, metric) -> value or None ('---')."""
    table: dict[AttackKey, float | None] = {}
    for attack in ATTACKS:
        entry = _raw()["attacks"][attack]
        scenario = entry["scenario"]
        for powertrain in POWERTRAINS:
            block = _phase_metrics(entry[powertrain], f"attacks.{attack}.{powertrain}")
            for (phase, metric), value in block.items():
                table[(attack, scenario, powertrain, phase, metric)] = value
    return table


def attack_scenarios() -> dict[str, str]:
    """The scenario the six-attack table reports for each attack."""
    return {attack: _raw()["attacks"][attack]["scenario"] for attack in ATTACKS}


def dpda_collision_table() -> dict[tuple[int, str], bool]:
    """DPDA collision status: (delay_s, scenario) -> True when the paper reports a collision."""
    table: dict[tuple[int, str], bool] = {}
    for row in _raw()["dpda_collisions"]:
        for scenario in SCENARIOS:
            table[(int(row["delay_s"]), scenario)] = bool(row[scenario])
    return table


def collision_times() -> list[CollisionTime]:
    """The first-collision times stated in the paper's text."""
    return [
        CollisionTime(
            attack=row["attack"],
            scenario=row["scenario"],
            powertrain=row["powertrain"],
            time_s=float(row["time_s"]),
            params=dict(row.get("params", {})),
        )
        for row in _raw()["collision_times"]
    ]


def collision_time_s(attack: str, scenario: str, powertrain: str) -> float | None:
    """The stated first-collision time of one run, or None when the paper states none."""
    label = scenario_label(scenario)
    for row in collision_times():
        if (row.attack, row.scenario, row.powertrain) == (attack, label, powertrain):
            return row.time_s
    return None


def risk_classification() -> dict[str, RiskRow]:
    """The risk table: attack -> RiskRow(class, {(column, powertrain): mark})."""
    rows: dict[str, RiskRow] = {}
    for attack, entry in _raw()["risk"].items():
        risk_class = entry["class"]
        if risk_class not in RISK_CLASSES:
            raise ConfigError(RESULTS_FILE, f"risk.{attack}.class", f"unknown class {risk_class!r}")
        marks: dict[tuple[str, str], str] = {}
        for column in RISK_COLUMNS:
            pair = entry[column]
            for powertrain, mark in zip(POWERTRAINS, pair):
                if mark not in RISK_MARKS:
                    raise ConfigError(RESULTS_FILE, f"risk.{attack}.{column}", f"unknown mark {mark!r}")
                marks[(column, powertrain)] = mark
        rows[attack] = RiskRow(attack=attack, risk_class=risk_class, marks=marks)
    return rows


def attack_parameters() -> dict[str, dict]:
    """Attack parameters the paper's text states (DPDA delays, BA phi, AVA k, ...)."""
    return {name: dict(values) for name, values in _raw()["attack_parameters"].items()}


def idm_table() -> dict[str, dict[str, float]]:
    """The IDM table by reference: type id -> parameters, read from the file the results name."""
    name = _raw()["idm"]["file"]
    text = resources.files("sumo_attacks.data").joinpath(name).read_text(encoding="utf-8")
    return {type_id: dict(values) for type_id, values in load_toml_text(text, name).items()}
