"""SUMO's output files as its options name them: where SUMO writes them, and moving them into a run's folder.

Two facts of SUMO 1.28 (`sumo --save-template`, and measured):
- `--output-prefix P` and `--output-suffix S` rename every output file, the plug-in's own too:
  P goes before the file's name (`out/trips.xml` -> `out/Ptrips.xml`), S before its extensions
  (`trips.xml.gz` -> `tripsS.xml.gz`), and `TIME` in either becomes the time SUMO started.
  `OutputNaming` says what a path becomes.
- The output options below are all of SUMO's options that name a file SUMO writes. A sweep's
  runs all read one configuration, so each would write the same files; `into_folder` gives each
  run its own copies (sumo_attacks/run/sumo_outputs.py).
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

from sumo_attacks.sumo.options import substitute_environment

#: SUMO's options that name an output file, each with its synonyms (`sumo --save-template`, 1.28)
OUTPUT_OPTIONS: dict[str, tuple[str, ...]] = {
    "netstate-dump": ("ndump", "netstate", "netstate-output"),
    "emission-output": (), "battery-output": (), "elechybrid-output": (), "chargingstations-output": (),
    "overheadwiresegments-output": (), "substations-output": (),
    "fcd-output": (), "person-fcd-output": ("person-fcd",), "full-output": (), "queue-output": (), "vtk-output": (),
    "amitran-output": (), "summary-output": ("summary",), "person-summary-output": (),
    "tripinfo-output": ("tripinfo",), "personinfo-output": ("personinfo",), "vehroute-output": ("vehroutes",),
    "personroute-output": ("personroutes",), "link-output": (), "railsignal-block-output": (),
    "railsignal-vehicle-output": (), "bt-output": (), "lanechange-output": (), "stop-output": (),
    "collision-output": (), "edgedata-output": (), "lanedata-output": (), "statistic-output": ("statistics-output",),
    "deadlock-output": (), "save-state.prefix": (), "save-state.files": (),
    "device.rerouting.output": (), "device.ssm.file": (), "device.toc.file": (),
    "device.taxi.dispatch-algorithm.output": (), "device.taxi.idle-algorithm.output": (),
    "log": ("log-file", "l"), "message-log": (), "error-log": (),
}
#: the options among them that take a comma-separated list of files
LIST_OPTIONS = frozenset({"save-state.files"})
#: SUMO's messages: the three options that send them to files
LOG_OPTIONS = ("log", "message-log", "error-log")
#: values that are not a file of the folder: SUMO's discard names, the terminal, a socket (host:port)
_NOT_A_FILE = re.compile(r"^(nul|NUL|/dev/null|-|stdout|stderr|[^/\\:]+:\d+)$")


def _given(options: Mapping[str, str], names: Sequence[str]) -> str | None:
    for name in names:
        value = options.get(name)
        if value is not None:
            return value
    return None


#: SUMO puts the suffix before the name's extensions: the dotted parts at its end of at most this many characters
EXTENSION_PART_CHARS = 4


@dataclass(frozen=True)
class OutputNaming:
    """What SUMO makes of an output path under `--output-prefix` and `--output-suffix` (measured, 1.28):
    the prefix goes before the file's name; the suffix before the extensions of the prefixed name,
    its dotted parts of at most 4 characters at the end (`t.xml.gz` -> `tS.xml.gz`, `a.bcdef.xml` ->
    `a.bcdefS.xml`, `noext` -> `noextS`)."""

    prefix: str = ""
    suffix: str = ""

    def applied(self, path: Path) -> Path:
        path = Path(path)
        if str(path) in ("nul", "NUL", "/dev/null") or not (self.prefix or self.suffix):
            return path
        name = self.prefix + path.name
        at, dot = len(name), name.rfind(".")
        while dot >= 0 and at - dot - 1 <= EXTENSION_PART_CHARS:
            at, dot = dot, name.rfind(".", 0, dot)
        return path.with_name(name[:at] + self.suffix + name[at:])


def output_naming(file_options: Mapping[str, str], extra: Mapping[str, str]) -> tuple[OutputNaming, list[str]]:
    """(the naming SUMO will apply, the options to give SUMO after `--` in place of the user's): `TIME`
    in the prefix or suffix (SUMO writes the time it started there) is given as the time now, so the
    plug-in knows the names SUMO writes."""
    prefix = extra.get("output-prefix", file_options.get("output-prefix", ""))
    suffix = extra.get("output-suffix", file_options.get("output-suffix", ""))
    if "TIME" not in prefix + suffix:
        return OutputNaming(prefix, suffix), []
    now = time.strftime("%Y-%m-%d-%H-%M-%S")
    prefix, suffix = prefix.replace("TIME", now, 1), suffix.replace("TIME", now, 1)
    return OutputNaming(prefix, suffix), ["--output-prefix", prefix, "--output-suffix", suffix]


def into_folder(file_options: Mapping[str, str], extra: Mapping[str, str], folder: Path) -> dict[str, str]:
    """Every output the configuration (`file_options`) or the options after `--` (`extra`, which
    win) name, sent into `folder` under its own file name: {option: the new value}. Two outputs of
    one file name keep both, the second under `OPTION.NAME`. Values that name no file (NUL, stdout,
    a socket) stay."""
    out: dict[str, str] = {}
    taken: set[str] = set()
    for option, synonyms in OUTPUT_OPTIONS.items():
        names = (option, *synonyms)
        value = _given(extra, names)
        if value is None:
            value = _given(file_options, names)
        if not value:
            continue
        moved = []
        for item in (value.split(",") if option in LIST_OPTIONS else [value]):
            item = item.strip()
            if not item or _NOT_A_FILE.match(item):
                moved.append(item)
                continue
            name = Path(item).name or option
            if name in taken:
                name = f"{option}.{name}"
            taken.add(name)
            moved.append(str(folder / name))
        out[option] = ",".join(moved)
    return out


#: additional-file elements that write an output, and the attribute that names it
ADDITIONAL_OUTPUTS: dict[str, str] = {
    "inductionLoop": "file", "e1Detector": "file", "instantInductionLoop": "file", "laneAreaDetector": "file",
    "e2Detector": "file", "entryExitDetector": "file", "e3Detector": "file", "edgeData": "file", "laneData": "file",
    "edgeRelations": "file", "tazRelations": "file", "routeProbe": "file", "vTypeProbe": "file", "timedEvent": "dest",
    "calibrator": "output",
}


def additional_outputs(files: Sequence[Path]) -> list[tuple[Path, str, str, Path]]:
    """(file, element, id, path) of every output the additional files (and the files they include)
    declare themselves, a detector's `file`, a calibrator's `output`, ...: the path relative to the
    file that names it, as SUMO reads it."""
    from sumo_attacks.sumo.xmlsafe import iter_elements  # lazy: loads lxml

    out = []
    for path in files:
        for element in iter_elements(Path(path), tuple(ADDITIONAL_OUTPUTS), includes=True):
            value = substitute_environment((element.get(ADDITIONAL_OUTPUTS[element.tag]) or "").strip())
            if value and not _NOT_A_FILE.match(value):
                named_in = Path(element.base) if element.base else Path(path)
                out.append((named_in, element.tag, element.get("id", ""), (named_in.parent / value).resolve()))
    return out
