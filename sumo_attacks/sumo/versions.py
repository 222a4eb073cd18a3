"""The installed SUMO packages: the four must be one SUMO release; their versions go into run.json.

eclipse-sumo (the binaries), libsumo, sumolib and traci are four wheels on PyPI that pip can
resolve to different releases (an upgrade of one, a pin of another). libsumo and the `sumo`
binary then disagree with the traci/sumolib Python code on constants and calls, which fails
late or, worse, quietly. So a run checks them before it starts SUMO.

libsumo prints (to stdout, on import) a warning when pyarrow's major.minor differs from the
Arrow it was built against (libsumo 1.28: Arrow 23). Its Arrow is bundled under a private
name (`libsumo.libs/libarrow-<hash>.so`), so the two never share memory here: SUMO writes its
own files and the plug-in reads them with pyarrow. `import_libsumo` turns that print into a
logged debug message.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import logging
import re
from importlib import metadata
from typing import Callable

from sumo_attacks.core.errors import ConfigError

log = logging.getLogger(__name__)

#: the four distributions that make one SUMO release
SUMO_PACKAGES = ("eclipse-sumo", "libsumo", "sumolib", "traci")
#: recorded beside them (results.parquet; libsumo's Arrow)
RECORDED_PACKAGES = (*SUMO_PACKAGES, "pyarrow")


def _release(version: str) -> tuple[int, ...]:
    """1.28.0 -> (1, 28, 0); a post/dev/local suffix (1.28.0.post1, 1.28.0+x) is the same release."""
    match = re.match(r"\d+(\.\d+)*", version.strip())
    numbers = tuple(int(x) for x in match.group(0).split(".")) if match else ()
    numbers = numbers[:3]
    return numbers + (0,) * (3 - len(numbers))


release_of = _release  # public: a SUMO version string's release, as a tuple to compare


def running_release(version: str) -> tuple[int, ...]:
    """The release of a running SUMO's version string ("SUMO 1.28.0", or a build's "SUMO v1_28_0+0123-abc");
    (0, 0, 0) when it cannot be read (callers take that for the newest)."""
    return _release(version.rpartition(" ")[2].lstrip("v").replace("_", "."))


def check_sumo_versions(version: Callable[[str], str] = metadata.version) -> dict[str, str | None]:
    """The versions of the four SUMO packages and pyarrow; ConfigError unless the four are one release.

    `version` is the metadata look-up (importlib.metadata.version; a test passes a fake).
    """
    found: dict[str, str | None] = {}
    for name in RECORDED_PACKAGES:
        try:
            found[name] = version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    missing = [n for n in SUMO_PACKAGES if found[n] is None]
    if missing:
        raise ConfigError("installation", ", ".join(missing),
                          f"not installed (sumo-attacks needs all of {', '.join(SUMO_PACKAGES)} at one version)")
    releases = {n: _release(found[n]) for n in SUMO_PACKAGES}
    if len(set(releases.values())) > 1:
        listed = ", ".join(f"{n} {found[n]}" for n in SUMO_PACKAGES)
        newest = max(releases.values())
        pins = " ".join(f"{n}=={'.'.join(map(str, newest))}" for n in SUMO_PACKAGES)
        raise ConfigError("installation", "SUMO packages", f"versions differ ({listed}); install one release: pip install {pins}")
    return found


def import_libsumo():
    """`import libsumo`, its pyarrow-version print (stdout) turned into a debug log message."""
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured):
        module = importlib.import_module("libsumo")
    text = " ".join(captured.getvalue().split())
    if text:
        log.debug("libsumo on import: %s", text)
    return module
