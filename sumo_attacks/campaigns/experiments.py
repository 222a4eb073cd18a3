"""The experiment catalog: the paper's runs, the alternative readings and the V2X attacks (pure data).

An Experiment is one run: a family (the attack with its parameters, e.g. "dpda-6s"), a paper
scenario ("I".."IV") and a powertrain; its id is `<family>_<scenario>_<powertrain>`.
`paper_experiments()` is the paper's list plus the alternative readings the report compares
against (`ALTERNATIVES`); `beyond_experiments()` the paper's families and the classic V2X
falsification attacks (`V2X_FAMILIES`, docs/beyond.md). Running them: sumo_attacks/campaigns/reproduce.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Sequence

from sumo_attacks.core.errors import ConfigError

SCENARIOS = ("I", "II", "III", "IV")
POWERTRAINS = ("ev", "ice")


@dataclass(frozen=True)
class Family:
    """An attack with fixed parameters, as the paper (or an alternative reading) runs it."""

    key: str  # "dpda-6s", "fa-hold": used in run ids and file names
    attack: str  # registered attack name
    params: tuple[tuple[str, Any], ...] = ()
    label: str = ""  # as the report prints it: "DPDA (6 s)"
    paper: bool = True  # False for an alternative reading the paper did not run
    reading: str = ""  # for alternatives: what is read differently, in one line

    @property
    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)


@dataclass(frozen=True)
class Experiment:
    family: Family
    scenario: str  # "I".."IV"
    powertrain: str  # "ev" | "ice"

    @property
    def id(self) -> str:
        return f"{self.family.key}_{self.scenario}_{self.powertrain}"

    def settings(self) -> dict[str, Any]:
        """The flat settings of the run (`sumo_attacks.run.runner.run_settings`)."""
        return {
            "scenario": f"paper-{self.scenario}",
            "powertrain": self.powertrain,
            "attack": self.family.attack,
            **self.family.params_dict,
        }


BASELINE = Family("baseline", "none", (), "Baseline (no attack)")
PAPER_FAMILIES = (
    BASELINE,
    Family("dpda-6s", "dpda", (("delay_s", 6.0),), "DPDA (6 s)"),
    Family("dpda-8s", "dpda", (("delay_s", 8.0),), "DPDA (8 s)"),
    Family("dpda-9s", "dpda", (("delay_s", 9.0),), "DPDA (9 s)"),
    Family("pa", "pa", (("source_offset", 1),), "PA"),
    Family("fa", "fa", (("mode", "equation"),), "FA"),
    Family("ba", "ba", (("hidden", 2), ("max_gap_m", 50.0)), "BA"),
    Family("ava", "ava", (("k", 0.002), ("omega_radps", 1.0), ("form", "1+ksin")), "AVA"),
    Family("ma-9s", "ma", (("delay_s", 9.0), ("source_offset", 1)), "MA (9 s)"),
)
ALTERNATIVES = (
    Family("fa-hold", "fa", (("mode", "hold"),), "FA (hold)", paper=False,
           reading="FA as the prose describes it: the vehicle physically holds v(t~) (mode=hold)"),
    Family("pa-j2", "pa", (("source_offset", 2),), "PA (j = i-2)", paper=False,
           reading="PA source read from the example M~(3,1): j two vehicles ahead (source_offset=2)"),
    Family("ma-9s-j2", "ma", (("delay_s", 9.0), ("source_offset", 2)), "MA (9 s, j = i-2)", paper=False,
           reading="MA with the PA source of M~(3,1): j two vehicles ahead (source_offset=2)"),
)

#: the family of each attack that the paper's six-attack table reports
TABLE_FAMILY = {"dpda": "dpda-6s", "pa": "pa", "fa": "fa", "ba": "ba", "ava": "ava", "ma": "ma-9s"}
#: the alternative reading of each paper family, where the code has one
ALTERNATIVE_OF = {"fa": "fa-hold", "pa": "pa-j2", "ma-9s": "ma-9s-j2"}


def families(include_alternatives: bool = True) -> tuple[Family, ...]:
    return PAPER_FAMILIES + (ALTERNATIVES if include_alternatives else ())


def family(key: str) -> Family:
    for f in families():
        if f.key == key:
            return f
    raise ConfigError("experiments", "family", f"unknown experiment family {key!r} (known: {', '.join(f.key for f in families())})")


def paper_experiments(include_alternatives: bool = True) -> list[Experiment]:
    """Every run of the paper (baseline, DPDA 6/8/9 s, PA, FA, BA, AVA, MA 9 s in 4 scenarios x
    2 powertrains), then the alternative readings."""
    return [
        Experiment(f, scenario, powertrain)
        for f in families(include_alternatives)
        for scenario in SCENARIOS
        for powertrain in POWERTRAINS
    ]


def select(experiments: Sequence[Experiment], families_: Iterable[str] | None = None,
           scenarios: Iterable[str] | None = None) -> list[Experiment]:
    """A subset by family key and scenario (None keeps all)."""
    fam = set(families_) if families_ is not None else None
    scen = set(scenarios) if scenarios is not None else None
    return [e for e in experiments if (fam is None or e.family.key in fam) and (scen is None or e.scenario in scen)]


# --------------------------------------------------------------------------- beyond the paper

V2X_FAMILIES = (
    Family("constant-gap", "constant", (("falsify", "position"), ("gap_m", 50.0)), "Constant position (gap 50 m)", paper=False),
    Family("constant-speed", "constant", (("falsify", "speed"), ("leader_speed_mps", 30.0)), "Constant speed (30 m/s)", paper=False),
    Family("offset-gap", "offset", (("gap_offset_m", 20.0),), "Position offset (+20 m)", paper=False),
    Family("random", "random", (("falsify", "both"), ("seed", 0)), "Random position and speed", paper=False),
    Family("eventual-stop", "eventual_stop", (), "Eventual stop", paper=False),
    Family("replay-5s", "replay", (("replay_s", 5.0),), "Replay (5 s)", paper=False),
    Family("dos", "dos", (("hold", "message"),), "DoS (last message held)", paper=False),
    Family("intermittent-ba", "intermittent", (("inner", "ba"), ("on_s", 5.0), ("off_s", 5.0)), "Intermittent BA (5 s on/off)", paper=False),
)


def beyond_families() -> tuple[Family, ...]:
    """The families `sumo-attacks beyond` runs: the paper's and the V2X attacks."""
    return PAPER_FAMILIES + V2X_FAMILIES


def beyond_experiments(families: Sequence[str] | None = None, scenarios: Sequence[str] = SCENARIOS,
                       powertrains: Sequence[str] = POWERTRAINS) -> list[Experiment]:
    """Every run of `sumo-attacks beyond` (families None: all of `beyond_families()`)."""
    chosen = [f for f in beyond_families() if families is None or f.key in families]
    return [Experiment(f, s, p) for f in chosen for s in scenarios for p in powertrains]
