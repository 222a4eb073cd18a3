"""Shared fixtures: a fresh output folder, editable copies of bundled scenarios, small FCD files."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Callable

import pytest

from sumo_attacks.core.resources import scenarios_dir


def pytest_xdist_auto_num_workers(config) -> int:
    """`-n auto` (pyproject's addopts): one worker per core, at most 4.

    Each worker holds libsumo and its runs; beyond 4 the SUMO tests' own worker pools (sweeps,
    the reduced reproduction) would compete with the workers for the cores.
    """
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, 4))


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


# --------------------------------------------------------------------------- generated user networks

VTYPES = """
  <vType id="acc" carFollowModel="IDM" accel="1.5" decel="2.0" delta="4" minGap="2" tau="1.2" maxSpeed="30" speedDev="0"/>
  <vType id="truck" vClass="truck" accel="1.0" decel="4.0" maxSpeed="22" speedDev="0" length="12"/>
"""


def _binary(name: str) -> str:
    from sumolib import checkBinary

    return checkBinary(name)


def _sumocfg(folder: Path, net: str, routes: str, end_s: float, step_s: float) -> Path:
    cfg = folder / "scenario.sumocfg"
    cfg.write_text(
        f"""<configuration>
  <input><net-file value="{net}"/><route-files value="{routes}"/></input>
  <time><begin value="0"/><end value="{end_s:g}"/><step-length value="{step_s:g}"/></time>
</configuration>
""",
        encoding="utf-8",
    )
    return cfg


@pytest.fixture(scope="module")
def highway(tmp_path_factory) -> Path:
    """2 km, 3 lanes, 33.33 m/s; IDM ACC cars (30 m/s) and slower trucks (22 m/s), 1 of each per 1.5 s."""
    d = tmp_path_factory.mktemp("highway")
    (d / "hw.nod.xml").write_text('<nodes><node id="a" x="0" y="0"/><node id="b" x="2000" y="0"/></nodes>')
    (d / "hw.edg.xml").write_text('<edges><edge id="hw" from="a" to="b" numLanes="3" speed="33.33"/></edges>')
    subprocess.run([_binary("netconvert"), "-n", "hw.nod.xml", "-e", "hw.edg.xml", "-o", "hw.net.xml"], cwd=d, check=True, capture_output=True)
    (d / "hw.rou.xml").write_text(f"""<routes>{VTYPES}
  <route id="r" edges="hw"/>
  <flow id="f" type="acc" route="r" begin="0" end="150" period="1.5" departLane="random" departSpeed="max"/>
  <flow id="t" type="truck" route="r" begin="0" end="150" period="1.5" departLane="random" departSpeed="max"/>
</routes>
""")
    return _sumocfg(d, "hw.net.xml", "hw.rou.xml", 150, 0.1)


@pytest.fixture(scope="module")
def grid(tmp_path_factory) -> Path:
    """netgenerate --grid 4x4, 150 m blocks, 2 lanes; flows across it in both directions, routed by SUMO."""
    d = tmp_path_factory.mktemp("grid")
    subprocess.run(
        [_binary("netgenerate"), "--grid", "--grid.number", "4", "--grid.length", "150", "--default.lanenumber", "2",
         "--default.speed", "16.67", "--no-turnarounds", "true", "-o", "grid.net.xml"],
        cwd=d, check=True, capture_output=True,
    )
    flows = []
    pairs = [("A0A1", "A2A3"), ("A3B3", "C3D3"), ("D3D2", "D1D0"), ("D0C0", "B0A0"), ("A1B1", "C1D1"), ("D2C2", "B2A2")]
    for k, (a, b) in enumerate(pairs):
        flows.append(f'  <flow id="g{k}" type="{"acc" if k % 2 == 0 else "truck"}" from="{a}" to="{b}" begin="0" end="100" period="4" departLane="best"/>')
        flows.append(f'  <flow id="h{k}" type="acc" from="{a}" to="{b}" begin="0" end="100" period="5" departLane="best"/>')
    (d / "grid.rou.xml").write_text("<routes>" + VTYPES + "\n".join(flows) + "\n</routes>\n")
    return _sumocfg(d, "grid.net.xml", "grid.rou.xml", 120, 0.1)
