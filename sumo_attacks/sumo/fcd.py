"""Streaming readers for SUMO's own outputs: FCD samples and collision events."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.sumo.xmlsafe import iter_elements

if TYPE_CHECKING:
    from sumo_attacks.sumo.fcd_csv import FcdSample


def __getattr__(name: str):
    # FcdSample (a sample of either format) lives with the CSV reader, which imports numpy and
    # pyarrow: loaded on first use, so that reading collisions (the CLI unpickling a run's
    # result) does not pay for them
    if name == "FcdSample":
        from sumo_attacks.sumo.fcd_csv import FcdSample  # lazy: loads numpy, pyarrow

        return FcdSample
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

#: the FCD files read as tables (pyarrow, sumo/fcd_csv.py): SUMO's CSV, compressed or not, and its Parquet
TABULAR_SUFFIXES = (".csv", ".csv.gz", ".parquet")


def is_tabular(path: Path) -> bool:
    """Whether an FCD path is SUMO's CSV or Parquet form (read as a table) rather than XML."""
    return Path(path).name.endswith(TABULAR_SUFFIXES)


#: what the runner asks SUMO to write into fcd.xml
FCD_ATTRIBUTES = ("type", "speed", "pos", "lane", "acceleration", "leaderID", "leaderGap", "leaderSpeed")
#: what the figures read of a ring run's FCD (speed and spacing per vehicle, the position along the
#: ring): writing FCD_ATTRIBUTES and the energy attributes as well costs SUMO about twice as much
FIGURE_FCD_ATTRIBUTES = ("type", "speed", "pos", "lane", "leaderID", "leaderGap")


def _vehicles_with_time(path: Path) -> Iterator[tuple[float, object]]:
    """(timestep time, <vehicle> element) in file order; the element is valid until the next item.

    The parent's time is parsed once per timestep, not once per vehicle (a 120 s ring run has
    ten vehicles in each of 3,636 timesteps).
    """
    path = Path(path)
    last_parent = None
    time_s = 0.0
    for element in iter_elements(path, ("timestep", "vehicle")):
        if element.tag != "vehicle":
            continue
        parent = element.getparent()
        if parent is not last_parent:
            if parent is None or parent.tag != "timestep":
                raise ConfigError(str(path), "vehicle", "vehicle sample outside a <timestep>")
            last_parent = parent
            time_s = _float(parent.get("time"), path, "timestep.time")
        yield time_s, element


def _gap_m(get) -> float | None:
    gap = get("leaderGap")
    if gap is None or gap == "":
        return None
    gap_m = float(gap)
    if gap_m < 0 and not get("leaderID"):
        return None  # SUMO writes leaderGap -1 when it found no leader
    return gap_m


def iter_fcd(path: Path) -> Iterator[FcdSample]:
    """Every vehicle sample of an FCD file (XML, or SUMO's CSV or Parquet: fcd.csv[.gz], fcd.parquet), in file
    order, without loading the file."""
    from sumo_attacks.sumo.fcd_csv import FcdSample, iter_samples  # lazy: loads numpy, pyarrow

    if is_tabular(path):
        yield from iter_samples(path)
        return
    for time_s, element in _vehicles_with_time(path):
        get = element.get
        pos = get("pos")
        yield FcdSample(
            time_s=time_s,
            vehicle_id=get("id", ""),
            vehicle_type=get("type", ""),
            speed_mps=_float(get("speed"), path, "vehicle.speed"),
            gap_m=_gap_m(get),
            pos_m=float(pos) if pos is not None else None,
            lane=get("lane", ""),
        )


#: what the metrics read of every vehicle sample besides its speed (SUMO writes both with
#: --fcd-output.max-leader-distance; the CSV reader asks for the same columns)
LEADER_ATTRIBUTES = ("leaderID", "leaderGap")


def iter_speed_gap(path: Path) -> Iterator[tuple[float, str, float, float | None]]:
    """(time_s, vehicle_id, speed_mps, gap_m) of every sample: what the metrics need, as plain tuples.
    A vehicle sample without the leader attributes is refused (ConfigError naming the file and the
    attribute), as the CSV reader refuses a file without their columns: no SSD or THW of NaN."""
    for time_s, element in _vehicles_with_time(path):
        get = element.get
        speed = get("speed")
        try:
            speed_mps = float(speed)
        except (TypeError, ValueError):
            speed_mps = _float(speed, path, "vehicle.speed")
        gap = get("leaderGap")
        if gap is None or get("leaderID") is None:
            _refuse_leaderless(path, element, time_s)
        yield time_s, get("id", ""), speed_mps, _gap_m(get)


def _refuse_leaderless(path: Path, element, time_s: float) -> None:
    missing = next(name for name in LEADER_ATTRIBUTES if element.get(name) is None)
    raise ConfigError(str(path), f"vehicle.{missing}",
                      f"vehicle {element.get('id', '')!r} at t={time_s:g} s has no {missing} (the metrics need "
                      f"{' and '.join(LEADER_ATTRIBUTES)}: SUMO's --fcd-output.max-leader-distance, and both in "
                      "--fcd-output.attributes when it is given)")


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
