"""What the input files SUMO loaded say and TraCI does not report: the `arrivalSpeed`/`arrivalPos`
of vehicles, trips and flows (sumo/arrival_rule.py), the lots of parking areas
(sumo/parking_lots.py) and the steps of variable speed signs (sumo/own_model.py's next limit), also
those in a sign's own `file`.

Read once, when first asked, in one streamed pass over the route and additional files SUMO loaded
(`--route-files`, `--additional-files`, as SUMO reports them, with the files they `<include>`); a
file whose bytes name neither an arrivalSpeed, a parking area, a variable speed sign nor an include
is not parsed at all.
Values are read as SUMO reads them; a value SUMO would refuse (it then does not run) or one the
plug-in cannot know (an arrivalPos SUMO draws: "random") leaves that one entry out, and a file that
cannot be read leaves that file out (its rule falls back to SUMO's area end / no arrival speed).
"""

from __future__ import annotations

import gzip
import math
import zlib
from pathlib import Path
from typing import NamedTuple

#: SUMO's spellings of a boolean (StringUtils::toBool)
TRUE_WORDS = frozenset({"1", "yes", "true", "on", "x", "t"})
_SCAN_WORDS = (b"arrivalSpeed", b"parkingArea", b"variableSpeedSign", b"include")
_SCAN_CHUNK = 1 << 20


class Arrival(NamedTuple):
    """A vehicle's (or a flow's) arrival as given: at `speed_mps`, at `pos_m` of the arrival edge
    (None: its end; negative: from the end), or at its centre; on the route's edge `edge_index`
    (None: the last)."""
    speed_mps: float
    pos_m: float | None
    center: bool = False
    edge_index: int | None = None


class Area(NamedTuple):
    """A parking area's roadside lots, its `<space>` lots and whether it is on the road."""
    roadside: int
    spaces: int
    on_road: bool


def number(text: str | None) -> float | None:
    """A finite number as SUMO writes one, else None."""
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def arrival_of(element) -> Arrival | None:
    """The arrival a vehicle, trip or flow element gives; None without an arrivalSpeed SUMO plans for."""
    speed = number(element.get("arrivalSpeed"))  # "current": SUMO does not brake for it
    if speed is None or speed < 0:
        return None
    pos_text = element.get("arrivalPos")
    center = pos_text is not None and pos_text.strip() == "center"
    pos = number(pos_text)
    if pos_text is not None and pos is None and not center and pos_text.strip() != "max":
        return None  # "random" (SUMO draws it), or what SUMO refuses
    edge_text = element.get("arrivalEdge")
    edge = number(edge_text)
    if edge_text is not None and (edge is None or edge != int(edge)):
        return None
    return Arrival(speed, pos, center, int(edge) if edge is not None and edge >= 0 else None)


def area_of(element) -> Area | None:
    """The lots of a parkingArea element; None when SUMO would refuse its capacity."""
    capacity = number(element.get("roadsideCapacity", "0"))
    if capacity is None or capacity < 0 or capacity != int(capacity):
        return None
    spaces = sum(1 for child in element if child.tag == "space")
    on_road = element.get("onRoad", "false").strip().lower() in TRUE_WORDS
    return Area(int(capacity), spaces, on_road)


def sign_steps(element) -> list[tuple[int, float | None]]:
    """A variableSpeedSign's steps as (time in ms, speed m/s), as MSLaneSpeedTrigger reads them; speed None
    for a step without a speed (or a negative one): the lanes' own speed again. A step with a time or a
    speed the plug-in cannot read is left out, so that no limit is foreseen there."""
    return [step for child in element if child.tag == "step" and (step := _sign_step(child)) is not None]


def sign_file_steps(path: Path) -> list[tuple[int, float | None]]:
    """The steps of a sign's `file` (its `<step>` elements, whatever the root), as sign_steps reads them."""
    from sumo_attacks.sumo.xmlsafe import iter_elements

    return [step for child in iter_elements(path, ("step",)) if (step := _sign_step(child)) is not None]


def _sign_step(child) -> tuple[int, float | None] | None:
    from sumo_attacks.core.errors import ConfigError
    from sumo_attacks.sumo.options import parse_time_s

    text = child.get("speed")
    speed = number(text)
    try:
        time_s = parse_time_s(child.get("time", ""), "", "time")
    except ConfigError:
        return None
    if text is not None and speed is None:
        return None  # a speed the plug-in cannot read
    if time_s < 0:
        return None
    return round(time_s * 1000.0), speed if speed is not None and speed >= 0 else None


def mentions(path: Path, words: tuple[bytes, ...] = _SCAN_WORDS) -> bool:
    """Whether the file's (decompressed) bytes hold any of `words`; True when that cannot be told
    from bytes (a file not in an ASCII-compatible encoding: UTF-16 or UTF-32)."""
    with open(path, "rb") as raw:
        packed = raw.read(2) == b"\x1f\x8b"
    keep = max(len(w) for w in words) - 1
    tail = b""
    with (gzip.open if packed else open)(path, "rb") as stream:
        first = True
        while True:
            chunk = stream.read(_SCAN_CHUNK)
            if first and (chunk[:2] in (b"\xff\xfe", b"\xfe\xff") or b"\x00" in chunk[:4]):
                return True  # the words are not these bytes
            first = False
            if not chunk:
                return False
            window = tail + chunk
            if any(w in window for w in words):
                return True
            tail = window[-keep:]


class LoadedInputs:
    """The arrivals and parking areas of one session's loaded files (read once, on first use)."""

    def __init__(self, session):
        self._session = session
        self._read_done = False
        self._vehicles: dict[str, Arrival] = {}
        self._flows: dict[str, Arrival] = {}
        self._areas: dict[str, Area] = {}
        self._signs: dict[str, dict[int, float]] = {}

    def arrivals(self) -> tuple[dict[str, Arrival], dict[str, Arrival]]:
        """(vehicle or trip id -> its arrival, flow id -> its vehicles' arrival)."""
        self._read()
        return self._vehicles, self._flows

    def parking_areas(self) -> dict[str, Area]:
        self._read()
        return self._areas

    def speed_signs(self) -> dict[str, dict[int, float]]:
        """lane id -> {time in ms: the speed a variable speed sign sets on it then}: a step without a speed
        sets the lane's own speed (the net's). A sign with a `file` of steps has those steps only (SUMO
        then ignores the sign's own)."""
        self._read()
        restored = [lane for lane, steps in self._signs.items() if None in steps.values()]
        if restored:
            own = self._net_speeds(set(restored))
            for lane in restored:
                steps = self._signs[lane]
                for time_ms in [k for k, speed in steps.items() if speed is None]:
                    if lane in own:
                        steps[time_ms] = own[lane]
                    else:
                        del steps[time_ms]  # the net's speed of the lane not known: not foreseen
        return self._signs

    def _net_speeds(self, lanes: set[str]) -> dict[str, float]:
        """The net file's speed of these lanes (one streamed pass); {} when it cannot be read."""
        from sumo_attacks.core.errors import ConfigError
        from sumo_attacks.sumo.xmlsafe import iter_elements

        out = {}
        try:
            net = Path(str(self._session._api.simulation.getOption("net-file")).strip())
            for element in iter_elements(net, ("lane",)):
                if element.get("id") in lanes and (speed := number(element.get("speed"))) is not None:
                    out[element.get("id")] = speed
        except (ConfigError, OSError, EOFError, zlib.error, KeyError, AttributeError):  # a net gone, an older SUMO
            return {}
        return out

    def _files(self) -> list[tuple[Path, bool]]:
        """(file, whether it is an additional file) in SUMO's loading order: additional files first."""
        sim = self._session._api.simulation
        out = []
        for option, additional in (("additional-files", True), ("route-files", False)):
            out += [(Path(f.strip()), additional) for f in str(sim.getOption(option)).split(",") if f.strip()]
        return out

    def _read(self) -> None:
        if self._read_done:
            return
        self._read_done = True
        try:
            files = self._files()
        except Exception:  # noqa: BLE001 - an older SUMO without getOption: nothing known, the rules stay off
            return
        from sumo_attacks.core.errors import ConfigError
        from sumo_attacks.sumo.xmlsafe import iter_elements

        for path, additional in files:
            tags = ("vehicle", "trip", "flow") + (("parkingArea", "variableSpeedSign") if additional else ())
            try:
                if not mentions(path):
                    continue
                for element in iter_elements(path, tags, includes=True):
                    self._take(element)
            except (ConfigError, OSError, EOFError, zlib.error):  # a file gone or unreadable: SUMO's own error, or left out
                continue

    def _take(self, element) -> None:
        ident = element.get("id")
        if not ident:
            return
        if element.tag == "variableSpeedSign":
            if file := (element.get("file") or "").strip():
                # relative to the file that names it; SUMO then reads the file's steps only, not the sign's own
                # (measured, 1.26 and 1.28)
                from sumo_attacks.core.errors import ConfigError

                try:
                    steps = sign_file_steps(Path(str(element.base or ".")).parent / file)
                except (ConfigError, OSError, EOFError, zlib.error):  # SUMO's own error, or not foreseen
                    return
            else:
                steps = sign_steps(element)
            for lane in (element.get("lanes") or "").split():
                self._signs.setdefault(lane, {}).update(steps)
            return
        if element.tag == "parkingArea":
            area = area_of(element)
            if area is not None:
                self._areas[ident] = area
            return
        arrival = arrival_of(element)
        if arrival is not None:
            (self._flows if element.tag == "flow" else self._vehicles)[ident] = arrival
