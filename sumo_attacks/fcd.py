"""Streaming readers for SUMO's own outputs: FCD samples and collision events."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from sumo_attacks.errors import ConfigError
from sumo_attacks.xmlsafe import iter_elements

#: what the runner asks SUMO to write into fcd.xml
FCD_ATTRIBUTES = ("type", "speed", "pos", "lane", "acceleration", "leaderID", "leaderGap", "leaderSpeed")


@dataclass(frozen=True, slots=True)
class FcdSample:
    time_s: float
    vehicle_id: str
    vehicle_type: str
    speed_mps: float
    gap_m: float | None  # SUMO's leaderGap: bumper to bumper; None when no leader was in range
    pos_m: float | None
    lane: str


def iter_fcd(path: Path) -> Iterator[FcdSample]:
    """Every vehicle sample of an FCD file, in file order, without loading the file."""
    time_s = None
    for element in iter_elements(Path(path), ("timestep", "vehicle")):
        if element.tag == "timestep":
            continue
        parent = element.getparent()
        if parent is not None and parent.tag == "timestep":
            time_s = _float(parent.get("time"), path, "timestep.time")
        if time_s is None:
            raise ConfigError(str(path), "vehicle", "vehicle sample outside a <timestep>")
        attrib = element.attrib
        gap = attrib.get("leaderGap")
        gap_m = float(gap) if gap not in (None, "") else None
        if gap_m is not None and gap_m < 0 and attrib.get("leaderID", "") == "":
            gap_m = None  # SUMO writes leaderGap -1 when it found no leader
        pos = attrib.get("pos")
        yield FcdSample(
            time_s=time_s,
            vehicle_id=attrib.get("id", ""),
            vehicle_type=attrib.get("type", ""),
            speed_mps=_float(attrib.get("speed"), path, "vehicle.speed"),
            gap_m=gap_m,
            pos_m=float(pos) if pos is not None else None,
            lane=attrib.get("lane", ""),
        )


@dataclass(frozen=True, slots=True)
class Collision:
    time_s: float
    collider: str
    victim: str
    kind: str


def read_collisions(path: Path) -> list[Collision]:
    """SUMO's --collision-output, one event per collider-victim pair.

    With --collision.action warn an overlap that persists is reported again every step; only
    the first report of each (collider, victim) pair is kept, so a row is a collision event.
    """
    seen = set()
    out = []
    for element in iter_elements(Path(path), ("collision",)):
        pair = (element.get("collider", ""), element.get("victim", ""))
        if pair in seen:
            continue
        seen.add(pair)
        out.append(Collision(_float(element.get("time"), path, "collision.time"), pair[0], pair[1], element.get("type", "")))
    out.sort(key=lambda c: (c.time_s, c.collider, c.victim))
    return out


def _float(text: str | None, path: Path, field: str) -> float:
    try:
        return float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(str(path), field, f"expected a number, got {text!r}") from None
