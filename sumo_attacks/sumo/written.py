"""Whether SUMO's output files were written whole.

SUMO does not report a write that failed: on a full disk, or past the file size limit of
`ulimit -f` (Python ignores SIGXFSZ, so libsumo's writes then just fail), it stops writing the
file and the run ends as if all went well (measured, SUMO 1.28: an FCD cut at exactly the
limit, 1,024,000 bytes under `ulimit -f 1000`, in the middle of a line, exit code 0). A run
must not publish such a file as finished: `check_written` refuses it with one line.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from sumo_attacks.core.errors import SimulationError

#: how the file types SUMO writes end when they are whole, trailing white space aside for XML
#: (gzip: not checkable without reading it all)
_ENDINGS = {".csv": b"\n", ".xml": b">", ".parquet": b"PAR1"}
_CLOSED = re.compile(rb"(</[\w:.-]+\s*>|/>)$")


def file_size_limit() -> int | None:
    """This process's file size limit in bytes (`ulimit -f`), None when there is none."""
    try:
        import resource
    except ImportError:  # pragma: no cover - not POSIX
        return None
    soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    return None if soft == resource.RLIM_INFINITY else soft


def check_written(folder: Path, out_dir: Path) -> None:
    """Raise SimulationError when a file SUMO wrote into `folder` (the run's work folder) is cut
    short: at the file size limit, without its proper ending, or on a disk with no space left."""
    folder = Path(folder)
    limit = file_size_limit()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        size = path.stat().st_size
        if limit is not None and size >= limit:
            raise SimulationError(f"{out_dir}: SUMO's {path.name} reached the file size limit ({limit} bytes, ulimit -f) "
                                  f"and is cut short; {out_dir} is left as it was")
        ending = _ENDINGS.get(path.suffix)
        if ending is not None and size > 0 and not _ends_with(path, ending):
            raise SimulationError(f"{out_dir}: SUMO's {path.name} ends in the middle (a full disk?); {out_dir} is left as it was")
    try:
        free = os.statvfs(folder).f_bavail
    except (OSError, AttributeError):  # pragma: no cover - not POSIX
        return
    if free == 0:
        raise SimulationError(f"{out_dir}: no space left on the device: SUMO's outputs may be cut short; {out_dir} is left as it was")


def _ends_with(path: Path, ending: bytes) -> bool:
    with path.open("rb") as fh:
        fh.seek(max(0, path.stat().st_size - 64))
        tail = fh.read()
    if ending == b">":  # XML: its root element closed, `</root>` (trailing white space aside)
        return _CLOSED.search(tail.rstrip()) is not None
    return tail.endswith(ending)
