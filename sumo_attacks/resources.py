"""Where the bundled scenarios and reference networks are, installed or in a source checkout."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

_SOURCE_ROOT = Path(__file__).resolve().parents[1]


def _bundled_dir(package: str, folder: str) -> Path | None:
    try:
        path = Path(str(resources.files(package)))
        if path.is_dir():
            return path
    except (ModuleNotFoundError, TypeError):
        pass
    candidate = _SOURCE_ROOT / folder
    return candidate if candidate.is_dir() else None


def scenarios_dir() -> Path | None:
    return _bundled_dir("sumo_attacks.scenarios", "scenarios")


def networks_dir() -> Path | None:
    return _bundled_dir("sumo_attacks.networks", "networks")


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
