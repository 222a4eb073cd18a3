"""The XML files SUMO will read for a .sumocfg, checked before SUMO starts.

SUMO parses its inputs with its own parser (Xerces), and an entity bomb in a net file crashes it
(under libsumo, the whole Python process). So every file the configuration names as input (net,
route, additional, weight and state files, and further configuration files), and those given as
SUMO options after `--`, is opened here first and refused with a ConfigError (exit 2) naming it if
its prolog declares a DOCTYPE (where entities, entity bombs and external DTDs live) or its root
element points at a schema other than SUMO's own (an external reference); so is every file these
`<include>` (SUMO reads an included file in its place), and an include that would include a file
within itself (SUMO recurses until it crashes).

Only the prolog and the root's start tag are read (and, of a file whose bytes name an include, its includes): without a DOCTYPE no entity can be declared,
so nothing later in the file can expand or fetch anything, and the check costs milliseconds on
any net size. A file that is not XML at all is left to SUMO, whose refusal is one line naming the file
(sumo/start_messages.py, exit 2). Gzipped files (which SUMO reads, recognised by content, not by name) are read
through gzip. Paths resolve as SUMO resolves them: those of a configuration file relative to
that file's folder, those after `--` relative to the working directory; file lists are
comma-separated (items may also be separated by spaces when the whole item is not a file).
An option given after `--` replaces the file's, as in SUMO, and only the files SUMO will read
are checked.
"""

from __future__ import annotations

import gzip
import re
import zlib
from pathlib import Path
from typing import Iterator, Sequence

from lxml import etree

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.sumo.options import environment_note, options_from_args, substitute_environment
from sumo_attacks.sumo.loaded_inputs import mentions
from sumo_attacks.sumo.xmlsafe import included_path, iter_elements, parse

#: SUMO options whose value is an XML file (or a list of them) that SUMO reads, and their aliases
INPUT_OPTIONS: dict[str, tuple[str, ...]] = {
    "configuration-file": ("configuration-file", "c"),
    "net-file": ("net-file", "n"),
    "route-files": ("route-files", "r"),
    "additional-files": ("additional-files", "a"),
    "weight-files": ("weight-files", "w"),
    "load-state": ("load-state",),
}
_ALIAS = {alias: name for name, aliases in INPUT_OPTIONS.items() for alias in aliases}
_XSI = "{http://www.w3.org/2001/XMLSchema-instance}"
#: schema locations SUMO resolves to its own local copies (SUMO_HOME/data/xsd)
_SUMO_SCHEMA = re.compile(r"^(https?://(sumo\.dlr\.de|sumo\.sourceforge\.net|eclipse\.dev/sumo)/xsd/[\w./-]+\.xsd\s*)+$")
_CHUNK = 64 * 1024
_MAX_PROLOG = 4 * 1024 * 1024  # a prolog (comments included) longer than this is not a SUMO file


def check_sumo_inputs(cfg_path: Path, extra_args: Sequence[str] = ()) -> None:
    """Refuse (ConfigError naming the file) any input of the configuration that is not plain XML."""
    cfg_path = Path(cfg_path)

    cli = {_ALIAS[k]: v for k, v in options_from_args(list(extra_args)).items() if k in _ALIAS}
    seen: set[Path] = set()
    for name, value in cli.items():
        for f in _split_files(value, Path.cwd()):
            _check(f, f"-- --{name}", seen, cli)
    _check(cfg_path, "--sumocfg", seen, cli)


def _check(path: Path, named_by: str, seen: set[Path], overridden: dict) -> None:
    """Check one file; for a configuration file, also every input it names (recursively)."""
    try:
        key = path.resolve()
    except (RuntimeError, OSError):  # Python raises RuntimeError for a symlink loop (3.13: OSError)
        raise ConfigError(str(path), "", f"a symbolic link loop, no file (named by {named_by})") from None
    if key in seen:
        return
    seen.add(key)
    if not path.is_file():
        problem = "not a regular file" if path.exists() else "file not found"
        raise ConfigError(str(path), "", f"{problem} (named by {named_by})")
    root = check_xml_prolog(path)
    if root is None:
        return
    if not _is_configuration(path, root):
        _check_includes(path, named_by, (key,))
        return
    for name, value in _config_options(path):
        if name in overridden:
            continue  # replaced by the option after `--`: SUMO never reads this one
        for f in _split_files(substitute_environment(value), path.parent):  # `${HOME}/net.xml`, as SUMO reads it
            _check(f, f"{name} of {path}{environment_note(value)}", seen, overridden)


def _check_includes(path: Path, named_by: str, chain: tuple[Path, ...]) -> None:
    """The files `path` includes (`<include href>`, which SUMO reads in its place, relative to the
    including file): each prolog-checked, and an include of a file that is already being included
    refused (SUMO would include it again without end and crash: a segmentation fault). A missing
    included file is SUMO's to report (it goes on without it). Only a file whose bytes name an
    include is parsed."""
    try:
        if not mentions(path, (b"include",)):
            return
    except (OSError, EOFError, zlib.error):  # a .gz broken past its prolog: SUMO's (and sumocfg's) error
        return
    try:
        hrefs = [element.get("href") for element in iter_elements(path, ("include",))]
    except ConfigError as exc:
        if exc.field == "DOCTYPE":
            raise
        return  # not XML: SUMO's refusal (sumo/start_messages.py)
    for href in hrefs:
        target = included_path(path, href)
        if target is None or not target.is_file():
            continue
        key = target.resolve()
        if key in chain:
            raise ConfigError(str(path), "include", f"{href!r} includes {target} within itself: SUMO would read it "
                                                    f"without end and crash (named by {named_by})")
        if check_xml_prolog(target) is not None:
            _check_includes(target, f"an include of {path}", chain + (key,))


def check_xml_prolog(path: Path) -> str | None:
    """Read `path` up to its root's start tag; refuse a DOCTYPE or a foreign schema. Returns the root tag.

    A file that is not XML at all is SUMO's to report (sumo/start_messages.py): only a DOCTYPE found in
    what was read before the parser gave up is refused here.
    """
    parser = etree.XMLPullParser(events=("start",), resolve_entities=False, no_network=True, load_dtd=False,
                                 dtd_validation=False, huge_tree=False)
    head = bytearray()  # what was read (at most _MAX_PROLOG + a chunk), to find a DOCTYPE the parser gave up on
    try:
        for chunk in _chunks(path):
            head += chunk
            parser.feed(chunk)
            for _event, element in parser.read_events():
                _refuse(path, element)
                return element.tag if isinstance(element.tag, str) else None
            if len(head) > _MAX_PROLOG:
                break
        else:
            parser.close()
    except etree.XMLSyntaxError:
        pass
    except (OSError, EOFError) as exc:  # unreadable, or a truncated/corrupt .gz
        raise ConfigError(str(path), "", f"cannot read ({_first_line(exc)})") from None
    if b"<!DOCTYPE" in head:
        raise ConfigError(str(path), "DOCTYPE", _REFUSED)
    return None


_REFUSED = "XML with a document type declaration (DTD/entities) is refused"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _refuse(path: Path, element) -> None:
    info = element.getroottree().docinfo
    if info.doctype or info.internalDTD is not None or info.externalDTD is not None:
        raise ConfigError(str(path), "DOCTYPE", _REFUSED)
    for attr in ("noNamespaceSchemaLocation", "schemaLocation"):
        value = element.get(_XSI + attr)
        if value is None:
            continue
        locations = value.split()[1::2] if attr == "schemaLocation" else [value]
        if not all(_SUMO_SCHEMA.match(loc) for loc in locations):
            raise ConfigError(str(path), f"xsi:{attr}", f"an external reference ({value!r}) is refused: only SUMO's own schemas")


def _chunks(path: Path) -> Iterator[bytes]:
    with open(path, "rb") as raw:
        gz = raw.read(2) == b"\x1f\x8b"
    opener = gzip.open if gz else open
    with opener(path, "rb") as stream:
        while True:
            chunk = stream.read(_CHUNK)
            if not chunk:
                return
            yield chunk


def _is_configuration(path: Path, root_tag: str) -> bool:
    return root_tag in ("configuration", "sumoConfiguration") or path.name.endswith((".sumocfg", ".sumocfg.gz"))


def _config_options(path: Path) -> Iterator[tuple[str, str]]:
    """(canonical option name, value) of each file option of a configuration (already prolog-checked)."""
    for element in parse(path).getroot().iter():
        if not isinstance(element.tag, str):
            continue
        name = _ALIAS.get(element.tag)
        if name is None:
            continue
        value = element.get("value", element.get("v", (element.text or "").strip()))
        if value:
            yield name, value


def _split_files(value: str, base: Path) -> list[Path]:
    out: list[Path] = []
    for item in (x.strip() for x in value.split(",")):
        if not item:
            continue
        if (base / item).is_file() or not any(c.isspace() for c in item):
            out.append(base / item)
        else:
            out.extend(base / part for part in item.split())
    return out
