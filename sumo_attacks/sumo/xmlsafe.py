"""Safe XML reading for every file the project itself reads (nets, routes, sumocfg, FCD, collisions).

Entity expansion, DTD loading and network access are off, and a document that declares a DTD
at all (where entity tricks live) is refused: SUMO's own files never need one.
"""

from __future__ import annotations

import gzip
import zlib
from pathlib import Path
from typing import Iterator

from lxml import etree

from sumo_attacks.core.errors import ConfigError


def _parser_kwargs() -> dict:
    return dict(resolve_entities=False, no_network=True, load_dtd=False, dtd_validation=False, huge_tree=False)


GZIP_MAGIC = b"\x1f\x8b"


def _source(path: Path):
    """What lxml reads: the path, or for a gzipped file (recognised by content, as SUMO does: its
    fcd.xml.gz) a stream of the decompressed bytes, which libxml2 does not decompress itself here."""
    with open(path, "rb") as f:
        packed = f.read(2) == GZIP_MAGIC
    return gzip.open(path, "rb") if packed else str(path)


def _unreadable(path: Path, source, exc: Exception) -> ConfigError:
    what = "not a readable gzip file" if not isinstance(source, str) else "cannot be read as XML"
    return ConfigError(str(path), "", f"{what} ({exc})")


def _open_bytes(path: Path):
    """The file's bytes, decompressed when it is gzipped (recognised by content)."""
    with open(path, "rb") as f:
        packed = f.read(2) == GZIP_MAGIC
    return gzip.open(path, "rb") if packed else open(path, "rb")


_CHUNK = 64 * 1024
INCLUDE = "include"  # SUMO's <include href="..."/>: the named file's elements, read in its place


def iter_elements(path: Path, tags: tuple[str, ...], includes: bool = False) -> Iterator[etree._Element]:
    """Stream the elements named `tags` (their attributes complete), clearing memory as it goes:
    whatever the root holds is dropped chunk by chunk, so memory stays flat also when nothing matches.

    With `includes`, an `<include href=.../>` is followed as SUMO follows it (GenericSAXHandler: the
    file relative to the including file's folder, read in its place); an included file that is
    missing or unreadable is skipped, as SUMO goes on without it, and so is one that would include
    itself again (SUMO recurses until it crashes; sumo/input_files.py refuses that before SUMO starts).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "", "file not found")
    yield from _iter(path, tuple(tags), includes, (path.resolve(),))


def _iter(path: Path, tags: tuple[str, ...], includes: bool, chain: tuple[Path, ...]) -> Iterator[etree._Element]:
    wanted = tags + ((INCLUDE,) if includes else ())
    try:
        stream = _open_bytes(path)
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot be read ({exc})") from None
    gz = isinstance(stream, gzip.GzipFile)
    try:
        probe = etree.XMLPullParser(events=("start",), base_url=str(path), **_parser_kwargs())  # finds the root's tag
        parser = None
        pending: list[bytes] = []
        root = None
        while True:
            chunk = stream.read(_CHUNK)
            if parser is None:
                if chunk:
                    pending.append(chunk)
                    probe.feed(chunk)
                    first = next(iter(probe.read_events()), None)
                    if first is None:
                        continue
                    root_tag = first[1].tag
                else:
                    probe.close()  # an empty or rootless document: its syntax error
                    return
                probe = None
                parser = etree.XMLPullParser(events=("start", "end"), tag=wanted + (root_tag,), base_url=str(path),
                                             **_parser_kwargs())
                for data in pending:
                    parser.feed(data)
                pending = []
            elif chunk:
                parser.feed(chunk)
            else:
                parser.close()
            for event, element in parser.read_events():
                if root is None:
                    _refuse_doctype(element.getroottree(), path)
                    root = element
                    continue
                if event == "start":
                    if includes and element.tag == INCLUDE:
                        yield from _included(path, element.get("href"), tags, chain)
                    continue
                if element.tag not in tags:
                    continue  # the root's tag, or an include
                yield element
                parent = element.getparent()
                if parent is not None and parent is not root and any(a.tag in tags for a in element.iterancestors()):
                    continue  # nested in an element still to come (a vType's carFollowing-*): it and its siblings are the outer one's
                element.clear(keep_tail=False)
                if parent is not None:
                    while element.getprevious() is not None:
                        del parent[0]
            if not chunk:
                return
            if root is not None and len(root) > 1:
                del root[:-1]  # what was read before the last (maybe open) child: done with
    except etree.XMLSyntaxError as exc:
        raise ConfigError(str(path), "", f"not well-formed XML ({exc})") from None
    except (OSError, EOFError, zlib.error) as exc:  # a broken .gz; or a plain file lxml cannot decode
        raise _unreadable(path, None if gz else str(path), exc) from None
    finally:
        stream.close()


def included_path(including: Path, href: str | None) -> Path | None:
    """The file an `<include href>` of `including` names, as SUMO resolves it; None without an href."""
    if not href:
        return None
    target = Path(href)
    return target if target.is_absolute() else Path(including).parent / target


def _included(path: Path, href: str | None, tags: tuple[str, ...], chain: tuple[Path, ...]) -> Iterator[etree._Element]:
    target = included_path(path, href)
    if target is None or not target.is_file():
        return
    key = target.resolve()
    if key in chain:
        return
    try:
        yield from _iter(target, tags, True, chain + (key,))
    except ConfigError:
        return  # SUMO reports the included file's error and goes on without the rest of it


def parse(path: Path) -> etree._ElementTree:
    """Parse a whole (small) XML file safely (gzipped too)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "", "file not found")
    parser = etree.XMLParser(**_parser_kwargs())
    source = _source(path)
    try:
        tree = etree.parse(source, parser)
    except etree.XMLSyntaxError as exc:
        raise ConfigError(str(path), "", f"not well-formed XML ({exc})") from None
    except (OSError, EOFError, zlib.error) as exc:  # a broken .gz; or a plain file lxml cannot decode
        raise _unreadable(path, source, exc) from None
    finally:
        if not isinstance(source, str):
            source.close()
    _refuse_doctype(tree, path)
    return tree


def _refuse_doctype(tree: etree._ElementTree, path: Path) -> None:
    info = tree.docinfo
    if info.doctype or info.internalDTD is not None or info.externalDTD is not None:
        raise ConfigError(str(path), "DOCTYPE", "XML with a document type declaration (DTD/entities) is refused")
