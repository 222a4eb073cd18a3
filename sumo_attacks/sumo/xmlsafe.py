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


def iter_elements(path: Path, tags: tuple[str, ...]) -> Iterator[etree._Element]:
    """Stream the elements named `tags` (their attributes complete), clearing memory as it goes."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "", "file not found")
    source = _source(path)
    try:
        context = etree.iterparse(source, events=("start", "end"), tag=tags, **_parser_kwargs())
        checked = False
        for event, element in context:
            if not checked:
                _refuse_doctype(element.getroottree(), path)
                checked = True
            if event == "end":
                yield element
                element.clear(keep_tail=False)
                parent = element.getparent()
                if parent is not None:
                    while element.getprevious() is not None:
                        del parent[0]
        if not checked:
            # no element of interest: still check the prolog of the (possibly empty) document
            parse(path)
    except etree.XMLSyntaxError as exc:
        raise ConfigError(str(path), "", f"not well-formed XML ({exc})") from None
    except (OSError, EOFError, zlib.error) as exc:  # a broken .gz; or a plain file lxml cannot decode
        raise _unreadable(path, source, exc) from None
    finally:
        if not isinstance(source, str):
            source.close()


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
