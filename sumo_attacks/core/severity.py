"""Severity classes of a run's outcome, as ComFASE and SUFI (fault/attack injection on SUMO) use them.

Pure: one peak deceleration, whether there was a collision and whether the attack changed
anything at all give one class. The thresholds are the named parameters below (the only place
they live); docs/messages.md and docs/beyond.md describe the classes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: peak deceleration up to this is "negligible"
NEGLIGIBLE_DECEL_MPS2 = 1.5  # [m/s^2]
#: ... up to this "benign"; above it "severe braking"
BENIGN_DECEL_MPS2 = 5.0  # [m/s^2]

NON_EFFECTIVE = "non-effective"
NEGLIGIBLE = "negligible"
BENIGN = "benign"
SEVERE = "severe"
COLLISION = "collision"
#: in increasing severity; a class's index is its rank (the weight of the consequence scores)
CLASSES = (NON_EFFECTIVE, NEGLIGIBLE, BENIGN, SEVERE, COLLISION)


@dataclass(frozen=True)
class SeverityThresholds:
    negligible_decel_mps2: float = NEGLIGIBLE_DECEL_MPS2  # [m/s^2]
    benign_decel_mps2: float = BENIGN_DECEL_MPS2  # [m/s^2]


def classify(peak_decel_mps2: float, collided: bool, deviated: bool = True,
             thresholds: SeverityThresholds = SeverityThresholds()) -> str:
    """The class of one outcome. `deviated`: the run differs from the attack-free one (an attack
    that never changed what a vehicle received or did is non-effective, whatever the braking)."""
    if collided:
        return COLLISION
    if not deviated:
        return NON_EFFECTIVE
    decel = peak_decel_mps2 if math.isfinite(peak_decel_mps2) else 0.0
    if decel <= thresholds.negligible_decel_mps2:
        return NEGLIGIBLE
    if decel <= thresholds.benign_decel_mps2:
        return BENIGN
    return SEVERE


def rank(severity_class: str) -> int:
    """0 (non-effective) .. 4 (collision)."""
    return CLASSES.index(severity_class)
