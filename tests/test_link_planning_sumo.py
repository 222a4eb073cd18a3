"""Where SUMO's safe speed decides a commanded step (a yielding link ahead), the command is the speed SUMO
plans the link from, as plain SUMO's car does (sumo/link_planning.py, run/controller.py).

A single-lane roundabout (netconvert --roundabouts.guess: the entries are minor links), every vehicle
deterministic (sigma 0, speedDev 0), 30 % taken over, `truth --command-truth`. Before, a commanded car
approaching an entry was commanded its own final speed (for IDM the entry lane's limit, 6.53 m/s), from
which SUMO planned its arrival at the entry and refused it the link where plain SUMO's car, planning from
v + accel dt, drove on; the queues amplified it (on a randomTrips roundabout of this shape, seeds 1 to 4:
IDM -6.47, -1.19, 0.00, -2.80 % targeted V_avg, Krauss +2.74, +2.99, 0.00, 0.00 %: docs/porting.md).
Now the commanded truth is plain SUMO's, sample for sample, on SUMO 1.26 and 1.28.
"""

from __future__ import annotations

import math

import pytest

from fcd_samples import plain_and_commanded_truth
from generated_nets import netconvert_net, write_sumocfg

pytestmark = pytest.mark.sumo

FCD_ROUNDING_MPS = 0.01 + 1e-9  # fcd.csv's speeds have two decimals
ARMS = ("E", "N", "W", "S")  # counter-clockwise, as the ring runs


def _roundabout(tmp_path, model: str, arm_m: float = 200.0, radius_m: float = 25.0):
    """Four arms into a one-way ring of radius_m (10 m/s), flows from every arm to every other one."""
    nodes, edges = [], []
    for k, arm in enumerate(ARMS):
        angle = k * math.pi / 2
        c, s = math.cos(angle), math.sin(angle)
        nodes.append(f'<node id="r{arm}" x="{radius_m * c:.2f}" y="{radius_m * s:.2f}" type="priority"/>')
        nodes.append(f'<node id="o{arm}" x="{(radius_m + arm_m) * c:.2f}" y="{(radius_m + arm_m) * s:.2f}"/>')
        nxt = ARMS[(k + 1) % 4]
        shape = " ".join(f"{radius_m * math.cos(angle + j * math.pi / 12):.2f},{radius_m * math.sin(angle + j * math.pi / 12):.2f}"
                         for j in range(7))
        edges.append(f'<edge id="ring{arm}{nxt}" from="r{arm}" to="r{nxt}" numLanes="1" speed="10" shape="{shape}"/>')
        edges.append(f'<edge id="in{arm}" from="o{arm}" to="r{arm}" numLanes="1" speed="14"/>')
        edges.append(f'<edge id="out{arm}" from="r{arm}" to="o{arm}" numLanes="1" speed="14"/>')
    netconvert_net(tmp_path, "n", "".join(nodes), "".join(edges), "--roundabouts.guess", "true", "--no-turnarounds", "true")
    flows = []
    for k, arm in enumerate(ARMS):
        for step in (1, 2, 3):  # to the next arm, across, and round to the one before
            route = [f"in{arm}"] + [f"ring{ARMS[(k + j) % 4]}{ARMS[(k + j + 1) % 4]}" for j in range(step)]
            route.append(f"out{ARMS[(k + step) % 4]}")
            flows.append(f'<flow id="f{arm}{step}" type="car" begin="{k + step}" end="150" period="{3 + 2 * step}">'
                         f'<route edges="{" ".join(route)}"/></flow>')
    (tmp_path / "r.rou.xml").write_text(f'<routes><vType id="car" carFollowModel="{model}" sigma="0" speedDev="0"/>'
                                        f'{"".join(flows)}</routes>')
    return write_sumocfg(tmp_path, "n.net.xml", "r.rou.xml", 220)


@pytest.mark.parametrize("model", ["IDM", "Krauss"])
def test_commanded_cars_enter_a_roundabout_as_plain_sumos_do(tmp_path, model):
    cfg = _roundabout(tmp_path, model)
    # seed 2 (which vehicles are taken over): without the rule, 14,891 of 21,171 Krauss samples apart, 9,494 of 23,720 IDM
    settings = {"sumocfg": str(cfg), "targets": "fraction:0.3", "window": "0:220", "seed": 2}
    truth, a, b = plain_and_commanded_truth(settings, tmp_path, "vehicle_lane", str)
    assert truth.summary["commands"] > 2000 and len(truth.attacked) > 30
    assert set(a) == set(b)  # the same vehicles in the network at the same times
    apart = [k for k in a if abs(a[k][0] - b[k][0]) > FCD_ROUNDING_MPS or a[k][1] != b[k][1]]
    assert not apart, f"{len(apart)} of {len(a)} samples apart, the first {min(apart, key=lambda k: float(k[1]))}"
