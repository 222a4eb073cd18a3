"""Where the bundled scenarios and reference networks are, installed or in a source checkout."""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent
_SOURCE_ROOT = _PACKAGE_DIR.parent


def _bundled_dir(folder: str) -> Path | None:
    """`sumo_attacks/<folder>` in an installed wheel, else `<folder>` at the top of a checkout."""
    for candidate in (_PACKAGE_DIR / folder, _SOURCE_ROOT / folder):
        if candidate.is_dir():
            return candidate
    return None


def scenarios_dir() -> Path | None:
    return _bundled_dir("scenarios")


def networks_dir() -> Path | None:
    return _bundled_dir("networks")


def bundled_network_path(name: str) -> Path | None:
    folder = networks_dir()
    if folder is None or not (folder / name).is_file():
        return None
    return folder / name


def bundled_scenario_names() -> list[str]:
    folder = scenarios_dir()
    if folder is None:
        return []
    return sorted(p.stem for p in folder.glob("*.toml"))
