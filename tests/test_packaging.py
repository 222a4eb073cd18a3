"""The wheel must carry every subpackage and the bundled data (pyproject lists packages explicitly)."""

from __future__ import annotations

import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def _setuptools_table() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]


def test_every_subpackage_is_listed():
    listed = set(_setuptools_table()["packages"])
    on_disk = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "sumo_attacks").rglob("__init__.py")
    }
    missing = on_disk - listed
    assert not missing, f"add to [tool.setuptools] packages in pyproject.toml: {sorted(missing)}"


def test_bundled_folders_are_mapped_into_the_package():
    table = _setuptools_table()
    mapping = table["package-dir"]
    assert mapping["sumo_attacks.scenarios"] == "scenarios"
    assert mapping["sumo_attacks.networks"] == "networks"
    assert mapping["sumo_attacks.scenarios.sweeps"] == "scenarios/sweeps"
    assert any((ROOT / "scenarios" / "sweeps").glob("*.toml"))
    assert any((ROOT / "scenarios").glob("paper-*.toml"))
    assert (ROOT / "networks" / "ring300.net.xml").is_file()
    data = table["package-data"]
    assert "*.toml" in data["sumo_attacks.scenarios"] and "*.net.xml" in data["sumo_attacks.networks"]
    assert "*.toml" in data["sumo_attacks.scenarios.sweeps"]
