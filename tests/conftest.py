"""Shared fixtures: a fresh output folder, editable copies of bundled scenarios, small FCD files."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import pytest

from sumo_attacks.core.resources import scenarios_dir


@pytest.fixture
def out_dir(tmp_path: Path) -> Path:
    """An output folder that does not exist yet (the runner creates it)."""
    return tmp_path / "out"


@pytest.fixture
def bundled_scenario_text() -> Callable[[str], str]:
    """The text of a bundled scenario file, e.g. bundled_scenario_text('paper-IV')."""

    def read(name: str) -> str:
        folder = scenarios_dir()
        assert folder is not None, "bundled scenarios not found"
        return (folder / f"{name}.toml").read_text(encoding="utf-8")

    return read


@pytest.fixture
def scenario_file(tmp_path: Path, bundled_scenario_text) -> Callable[..., Path]:
    """Write a copy of a bundled scenario with textual replacements; returns its path.

    scenario_file("paper-IV", ("lanes = 1", "lanes = 0")) -> a file whose ring.lanes is 0.
    Each replacement must match exactly once, so an edit of the bundled file cannot silently
    turn a test into a no-op.
    """

    def write(name: str = "paper-IV", *replacements: tuple[str, str], append: str = "", filename: str = "") -> Path:
        text = bundled_scenario_text(name)
        for old, new in replacements:
            assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times in {name}.toml"
            text = text.replace(old, new)
        path = tmp_path / (filename or f"{name}-edited.toml")
        path.write_text(text + append, encoding="utf-8")
        return path

    return write


def fcd_xml(timesteps: list[tuple[float, list[dict]]]) -> str:
    """A hand-made SUMO FCD document: [(time_s, [{'id':..., 'speed':..., 'leaderGap':...}, ...])]."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<fcd-export>"]
    for time_s, vehicles in timesteps:
        lines.append(f'    <timestep time="{time_s:.2f}">')
        for v in vehicles:
            attrs = " ".join(f'{k}="{val}"' for k, val in v.items())
            lines.append(f"        <vehicle {attrs}/>")
        lines.append("    </timestep>")
    lines.append("</fcd-export>")
    return "\n".join(lines) + "\n"


@pytest.fixture
def write_fcd(tmp_path: Path) -> Callable[[list], Path]:
    """Write fcd_xml(timesteps) to a file and return its path."""
    counter = {"n": 0}

    def write(timesteps: list) -> Path:
        counter["n"] += 1
        path = tmp_path / f"fcd{counter['n']}.xml"
        path.write_text(fcd_xml(timesteps), encoding="utf-8")
        return path

    return write
