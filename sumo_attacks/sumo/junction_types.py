"""Junctions of a SUMO network by type, read from its net file: those without right-of-way logic
(type `unregulated`, and `traffic_light_unregulated`: a light and no further rules), and the `zipper`
merges.

SUMO 1.26-1.28 crash (SIGSEGV) in `vehicle.getJunctionFoes` when the distance asked reaches a
junction of either type (netgenerate's spider centre is `unregulated`; measured on plain libsumo, no
plug-in involved, on netgenerate grids of every junction type it makes: only these two crash).
TraCI does not report a junction's type, so it is read here from the net file the simulation
loaded. The file is scanned as bytes for `<junction ...>` start tags (no XML parser, so
no entity expansion), plain or gzip.
"""

from __future__ import annotations

import gzip
import re
from functools import lru_cache
from pathlib import Path

_TAG = re.compile(rb"<junction\s[^>]*>")
_ID = re.compile(rb'\sid\s*=\s*"([^"]*)"')
_UNREGULATED = re.compile(rb'\stype\s*=\s*"(?:traffic_light_)?unregulated"')
_ZIPPER = re.compile(rb'\stype\s*=\s*"zipper"')


@lru_cache(maxsize=8)
def unregulated_junctions(net_file: str) -> frozenset[str]:
    """The ids of this net file's junctions without right-of-way logic (empty when it cannot be read)."""
    return _junctions(net_file, _UNREGULATED)


@lru_cache(maxsize=8)
def zipper_junctions(net_file: str) -> frozenset[str]:
    """The ids of this net file's zipper junctions (empty when it cannot be read)."""
    return _junctions(net_file, _ZIPPER)


def _junctions(net_file: str, of_type: re.Pattern) -> frozenset[str]:
    path = Path(net_file)
    try:
        raw = path.read_bytes()
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
    except (OSError, EOFError, gzip.BadGzipFile):
        return frozenset()
    out = set()
    for tag in _TAG.finditer(raw):
        text = tag.group(0)
        if of_type.search(text):
            found = _ID.search(text)
            if found:
                out.add(found.group(1).decode("utf-8", "replace"))
    return frozenset(out)
