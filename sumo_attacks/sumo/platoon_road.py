"""The platoon's straight road (netconvert) and its vehicles: a leader and N CACC followers.

Vehicles are named `leader`, `1`, `2`, ... (1 right behind the leader), placed at equilibrium
spacing and speed at t = 0 on one straight edge.
"""

from __future__ import annotations

import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from sumo_attacks.core.cacc import CaccParams
from sumo_attacks.core.errors import SimulationError

LEADER_ID = "leader"
VEHICLE_LENGTH_M = 5.0  # [m]


@dataclass(frozen=True)
class PlatoonLayout:
    road_length_m: float
    lane_speed_mps: float
    followers: int
    initial_speed_mps: float
    cacc: CaccParams

    @property
    def follower_ids(self) -> tuple[str, ...]:
        return tuple(str(k) for k in range(1, self.followers + 1))

    @property
    def initial_gap_m(self) -> float:
        """Bumper-to-bumper equilibrium spacing of SUMO 1.28's CACC: minGap + tau v."""
        return self.cacc.min_gap_m + self.cacc.headway_s * self.initial_speed_mps


def write_straight_net(length_m: float, lane_speed_mps: float, output: Path) -> Path:
    """One straight one-lane edge `road` of `length_m` from x = 0, generated with netconvert."""
    from sumolib import checkBinary  # deferred: importing sumolib looks for SUMO

    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="road-", dir=output.parent) as tmp:
        tmpdir = Path(tmp)
        (tmpdir / "road.nod.xml").write_text(
            f'<nodes>\n    <node id="start" x="0" y="0"/>\n    <node id="end" x="{length_m:.3f}" y="0"/>\n</nodes>\n',
            encoding="utf-8")
        (tmpdir / "road.edg.xml").write_text(
            f'<edges>\n    <edge id="road" from="start" to="end" numLanes="1" speed="{lane_speed_mps:.3f}" '
            f'length="{length_m:.3f}"/>\n</edges>\n', encoding="utf-8")
        partial = tmpdir / "road.net.xml"
        cmd = [checkBinary("netconvert"), "--node-files", str(tmpdir / "road.nod.xml"),
               "--edge-files", str(tmpdir / "road.edg.xml"), "--output-file", str(partial)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SimulationError(f"netconvert failed: {proc.stderr.strip().splitlines()[-1:]}")
        partial.replace(output)
    return output


def cacc_vtype_xml(type_id: str, p: CaccParams) -> str:
    """A SUMO vType of carFollowModel CACC with the parameters of `p` (SUMO's attribute names)."""
    return (
        f'    <vType id="{type_id}" carFollowModel="CACC" length="{VEHICLE_LENGTH_M}" minGap="{p.min_gap_m}" '
        f'accel="{p.accel_mps2}" decel="{p.decel_mps2}" emergencyDecel="{p.emergency_decel_mps2}" '
        f'apparentDecel="{p.decel_mps2}" maxSpeed="{p.max_speed_mps}" tau="{p.headway_s}" speedFactor="1" speedDev="0" '
        f'sigma="0" collisionMinGapFactor="0" '
        f'speedControlGainCACC="{p.speed_control_gain}" gapClosingControlGainGap="{p.gap_closing_gain_gap}" '
        f'gapClosingControlGainGapDot="{p.gap_closing_gain_gap_dot}" gapControlGainGap="{p.gap_control_gain_gap}" '
        f'gapControlGainGapDot="{p.gap_control_gain_gap_dot}" collisionAvoidanceGainGap="{p.collision_avoidance_gain_gap}" '
        f'collisionAvoidanceGainGapDot="{p.collision_avoidance_gain_gap_dot}" headwayTimeCACCToACC="{p.headway_acc_s}"/>'
    )


def platoon_routes_xml(layout: PlatoonLayout) -> str:
    """The leader at the front, followers behind at the equilibrium spacing, all at the initial speed."""
    lines = ["<routes>", cacc_vtype_xml("cacc", layout.cacc), '    <route id="road" edges="road"/>']
    spacing = layout.initial_gap_m + VEHICLE_LENGTH_M
    front = VEHICLE_LENGTH_M + spacing * layout.followers + 1.0
    ids = (LEADER_ID,) + layout.follower_ids
    for k, vid in enumerate(ids):
        pos = front - k * spacing
        lines.append(f'    <vehicle id="{vid}" type="cacc" route="road" depart="0" departPos="{pos:.3f}" '
                     f'departSpeed="{layout.initial_speed_mps:.3f}" departLane="0"/>')
    lines.append("</routes>")
    return "\n".join(lines) + "\n"
