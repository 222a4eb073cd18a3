"""The outcome instruments every run carries besides the detectors: severity (always) and the V2X
message logs (`messages = "veremi"`), built for a RunConfig by its source (sumo_attacks/run/sources.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

from sumo_attacks.core.attacker_types import attacker_type
from sumo_attacks.run.config import RunConfig


def outcome_observers(config: RunConfig, *, fcd_file: Path | None, collisions_file: Path | None,
                      receivers: Sequence[str] = (), idm_for: Callable | None = None,
                      peak_decel_from: Callable | None = None) -> list:
    """The severity observer, and the message log when the config asks for it."""
    from sumo_attacks.run.severity import SeverityObserver  # lazy: loads lxml

    plan = config.plan
    onset = min(w[0] for w in plan.windows_s) if plan.attack != "none" and plan.windows_s else None
    out: list = [SeverityObserver(fcd_file=fcd_file, collisions_file=collisions_file, onset_s=onset,
                                  peak_decel_from=peak_decel_from)]
    if config.messages:
        from sumo_attacks.run.messages import MessageLogObserver

        out.append(MessageLogObserver(code=attacker_type(plan.attack, plan.params_dict), receivers=tuple(receivers),
                                      rate_hz=config.message_rate_hz, lookahead_m=plan.lookahead_m, idm_for=idm_for,
                                      message_format=config.messages))
    return out
