"""Market-penetration settings: `acc_penetration_pct`, `attacked_count` and `attacked_fraction`
draw a ring's ACC vehicles and attack targets from the run's seed before the run."""

from __future__ import annotations

import math
import random
from typing import Any, Mapping

from sumo_attacks import api
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run.config import SUMOCFG_KEY

PENETRATION_KEYS = ("acc_penetration_pct", "attacked_count", "attacked_fraction")


def round_half_up(x: float) -> int:
    return int(math.floor(x + 0.5))


def draw_fleet(
    vehicles: int,
    seed: int,
    acc_penetration_pct: float | None = None,
    acc_vehicles: tuple[int, ...] = (),
    attacked_count: int | None = None,
    attacked_fraction: float | None = None,
) -> tuple[list[int], list[int]]:
    """(ACC vehicles, attacked vehicles) on a ring of vehicles 1..N, drawn from `seed`.

    With a penetration, round(pct/100 * N) vehicles (at least one) are ACC, placed at random;
    without one the given `acc_vehicles` stay. The attacked vehicles are drawn among the ACC ones:
    `attacked_count` of them (at most all) or round(fraction * ACC count) (at least one).
    """
    rng = random.Random(f"sumo-attacks/penetration/{seed}")
    if acc_penetration_pct is not None:
        n_acc = min(vehicles, max(1, round_half_up(acc_penetration_pct / 100.0 * vehicles)))
        acc = sorted(rng.sample(range(1, vehicles + 1), n_acc))
    else:
        acc = sorted(acc_vehicles)
    if attacked_count is not None:
        k = min(attacked_count, len(acc))
    elif attacked_fraction is not None:
        k = min(len(acc), max(1, round_half_up(attacked_fraction * len(acc))))
    else:
        return acc, []
    return acc, sorted(rng.sample(acc, k))


def _check_penetration(settings: Mapping[str, Any], source: str, field_of) -> None:
    pct = settings.get("acc_penetration_pct")
    if pct is not None and (isinstance(pct, bool) or not isinstance(pct, (int, float)) or not 0 < pct <= 100):
        raise ConfigError(source, field_of("acc_penetration_pct"), f"expected a percentage in (0, 100], got {pct!r}")
    count = settings.get("attacked_count")
    if count is not None and (isinstance(count, bool) or not isinstance(count, int) or count < 1):
        raise ConfigError(source, field_of("attacked_count"), f"expected a whole number >= 1, got {count!r}")
    frac = settings.get("attacked_fraction")
    if frac is not None and (isinstance(frac, bool) or not isinstance(frac, (int, float)) or not 0 < frac <= 1):
        raise ConfigError(source, field_of("attacked_fraction"), f"expected a fraction in (0, 1], got {frac!r}")
    if count is not None and frac is not None:
        raise ConfigError(source, field_of("attacked_fraction"), "give attacked_count or attacked_fraction, not both")
    if pct is not None and "fleet.acc_vehicles" in settings:
        raise ConfigError(source, field_of("acc_penetration_pct"), "draws fleet.acc_vehicles: do not set both")
    if (count is not None or frac is not None) and ("targets" in settings or "attack.targets" in settings):
        name = "attacked_count" if count is not None else "attacked_fraction"
        raise ConfigError(source, field_of(name), "draws the attack targets: do not set targets as well")
    if any(k in settings for k in PENETRATION_KEYS) and SUMOCFG_KEY in settings:
        raise ConfigError(source, field_of(SUMOCFG_KEY), "acc_penetration_pct / attacked_* draw vehicles of a ring scenario, not of a sumocfg")


def resolve_settings(settings: Mapping[str, Any], source: str = "sweep", field_of=None) -> dict[str, Any]:
    """Settings for `api.run`: penetration keys replaced by the drawn `fleet.acc_vehicles` and `targets`."""
    field_of = field_of or (lambda key: key)
    if not any(k in settings for k in PENETRATION_KEYS):
        return dict(settings)
    _check_penetration(settings, source, field_of)
    plain = {k: v for k, v in settings.items() if k not in PENETRATION_KEYS}
    scenario = api.load(plain).scenario
    acc, attacked = draw_fleet(
        scenario.fleet.vehicles,
        scenario.simulation.seed,
        acc_penetration_pct=settings.get("acc_penetration_pct"),
        acc_vehicles=scenario.fleet.acc_vehicles,
        attacked_count=settings.get("attacked_count"),
        attacked_fraction=settings.get("attacked_fraction"),
    )
    out = dict(plain)
    out["fleet.acc_vehicles"] = acc
    if attacked:
        out["targets"] = attacked
    return out
