"""Networks: the paper's ring road, generated from parameters with SUMO's netconvert."""

from __future__ import annotations

import math
import re
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from sumo_attacks.core.errors import ConfigError, SimulationError
from sumo_attacks.core.resources import bundled_network_path

RING_EDGES = 4  # the loop is cut into this many edges of equal, explicit length
MIN_EDGE_LENGTH_M = 0.1  # netconvert's shortest edge (a shorter explicit length becomes this)

#: the committed reference net (networks/ring300.net.xml) is generated with these parameters
REFERENCE_RING_FILE = "ring300.net.xml"


@dataclass(frozen=True)
class RingSpec:
    """A closed single- or multi-lane loop of exactly `length_m` drivable metres."""

    length_m: float = 300.0
    lanes: int = 1
    lane_speed_mps: float = 50.0  # above every vType's desired speed (ICE-ACC: 44.11 m/s)

    @property
    def edge_ids(self) -> tuple[str, ...]:
        return tuple(f"e{i}" for i in range(RING_EDGES))

    @property
    def edge_length_m(self) -> float:
        return self.length_m / RING_EDGES

    def locate(self, distance_m: float) -> tuple[int, float]:
        """(edge index, position on that edge) of a point `distance_m` along the loop from e0's start."""
        d = distance_m % self.length_m
        index = min(int(d // self.edge_length_m), RING_EDGES - 1)
        return index, d - index * self.edge_length_m


REFERENCE_RING = RingSpec()


def _ring_nodes_xml(spec: RingSpec) -> str:
    radius = spec.length_m / (2 * math.pi)
    rows = []
    for i in range(RING_EDGES):
        angle = 2 * math.pi * i / RING_EDGES
        rows.append(f'    <node id="n{i}" x="{radius * math.cos(angle):.3f}" y="{radius * math.sin(angle):.3f}"/>')
    return "<nodes>\n" + "\n".join(rows) + "\n</nodes>\n"


def _ring_edges_xml(spec: RingSpec) -> str:
    rows = []
    for i in range(RING_EDGES):
        rows.append(
            f'    <edge id="e{i}" from="n{i}" to="n{(i + 1) % RING_EDGES}" numLanes="{spec.lanes}" '
            f'speed="{spec.lane_speed_mps:.2f}" length="{spec.edge_length_m:.3f}"/>'
        )
    return "<edges>\n" + "\n".join(rows) + "\n</edges>\n"


def validate_ring(spec: RingSpec, source: str = "ring") -> None:
    if not (isinstance(spec.length_m, (int, float)) and math.isfinite(spec.length_m) and spec.length_m > 0):
        raise ConfigError(source, "length_m", f"expected a positive length in metres, got {spec.length_m!r}")
    if spec.length_m < RING_EDGES * MIN_EDGE_LENGTH_M:
        # netconvert makes a shorter edge MIN_EDGE_LENGTH_M long: the ring would not have the length asked for
        raise ConfigError(source, "length_m", f"expected at least {RING_EDGES * MIN_EDGE_LENGTH_M:g} m ({RING_EDGES} edges of "
                          f"netconvert's shortest, {MIN_EDGE_LENGTH_M:g} m), got {spec.length_m!r}")
    if not (isinstance(spec.lanes, int) and 1 <= spec.lanes <= 8):
        raise ConfigError(source, "lanes", f"expected a whole number of lanes from 1 to 8, got {spec.lanes!r}")
    if not (math.isfinite(spec.lane_speed_mps) and spec.lane_speed_mps > 0):
        raise ConfigError(source, "lane_speed_mps", f"expected a positive speed, got {spec.lane_speed_mps!r}")


def write_ring_net(spec: RingSpec, output: Path) -> Path:
    """Generate the ring with netconvert into `output` (written atomically)."""
    from sumolib import checkBinary  # deferred: importing sumolib looks for SUMO

    validate_ring(spec)
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ring-", dir=output.parent) as tmp:
        tmpdir = Path(tmp)
        (tmpdir / "ring.nod.xml").write_text(_ring_nodes_xml(spec), encoding="utf-8")
        (tmpdir / "ring.edg.xml").write_text(_ring_edges_xml(spec), encoding="utf-8")
        partial = tmpdir / "ring.net.xml"
        cmd = [
            checkBinary("netconvert"),
            "--node-files", str(tmpdir / "ring.nod.xml"),
            "--edge-files", str(tmpdir / "ring.edg.xml"),
            # internal junction lanes would add ~0.16 m per junction to the loop
            "--no-internal-links", "true",
            "--no-turnarounds", "true",
            "--output-file", str(partial),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SimulationError(f"netconvert failed: {proc.stderr.strip().splitlines()[-1:]}")
        partial.replace(output)
    return output


def ring_net_for(spec: RingSpec, workdir: Path) -> Path:
    """The committed reference net when `spec` is the reference ring, else a fresh one in `workdir`."""
    if spec == REFERENCE_RING:
        path = bundled_network_path(REFERENCE_RING_FILE)
        if path is not None:
            return path
    return write_ring_net(spec, Path(workdir) / "ring.net.xml")


_COMMENT = re.compile(r"<!--.*?-->", re.S)


def net_content(path: Path) -> str:
    """A net file's XML without comments (netconvert's header names the date and the paths)."""
    return _COMMENT.sub("", Path(path).read_text(encoding="utf-8")).strip()
