"""Where the bundled scenarios and reference networks are, installed or in a source checkout."""

from __future__ import annotations

from pathlib import Path

from sumo_attacks.core.errors import ConfigError, did_you_mean

_PACKAGE_DIR = Path(__file__).resolve().parent.parent  # sumo_attacks/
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


def resolve_toml(name_or_path: str, folder: Path | None, kind: str) -> Path:
    """A path to a .toml file, or the name of one bundled in `folder` (`paper-IV`, `dpda-delay`)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ConfigError(str(path), "", f"{kind} file not found")
        return path
    if folder is not None and (folder / f"{name_or_path}.toml").is_file():
        return folder / f"{name_or_path}.toml"
    names = sorted(p.stem for p in folder.glob("*.toml")) if folder is not None and folder.is_dir() else []
    raise ConfigError(kind, name_or_path, f"unknown {kind}{did_you_mean(name_or_path, names)} "
                                          f"(bundled: {', '.join(names) or 'none installed'}; or give a path to a .toml file)")
