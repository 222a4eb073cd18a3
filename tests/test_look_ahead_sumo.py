"""SUMO's own model looks for leaders only so far ahead, lane by lane (sumo/look_ahead.py): a leader beyond is
not followed. TraCI's getLeader names it and getFollowSpeed follows it, which an IDM car's follow speed feels
at 40 m and more; so commanded IDM cars drove slower than plain SUMO's on a road of short edges.
"""

from __future__ import annotations

import pytest

from fcd_samples import plain_and_commanded_truth
from generated_nets import netconvert_net, write_sumocfg

pytestmark = pytest.mark.sumo


def test_a_leader_beyond_sumos_look_ahead_is_not_followed(tmp_path):
    # 1500 m of 30 m edges at 10 m/s, an IDM car every 4 s (about 40 m apart): the leader is often two lanes
    # ahead, beyond the lanes SUMO looks at (dist = maxV dt + brakeGap(maxV), about 25 m here)
    nodes = "".join(f'<node id="n{k}" x="{k * 30}" y="0"/>' for k in range(51))
    edges = "".join(f'<edge id="e{k}" from="n{k}" to="n{k + 1}" numLanes="1" speed="10"/>' for k in range(50))
    netconvert_net(tmp_path, "n", nodes, edges)
    route = " ".join(f"e{k}" for k in range(50))
    (tmp_path / "r.rou.xml").write_text(f'<routes><vType id="car" carFollowModel="IDM" sigma="0" speedDev="0"/>'
                                        f'<route id="r" edges="{route}"/><flow id="f" type="car" route="r" begin="0" '
                                        'end="200" period="4" departSpeed="max"/></routes>')
    cfg = write_sumocfg(tmp_path, "n.net.xml", "r.rou.xml", 300, step_length_s=0.5)
    settings = {"sumocfg": str(cfg), "targets": "fraction:0.5", "window": "0:300", "seed": 1}
    truth, a, b = plain_and_commanded_truth(settings, tmp_path, "vehicle_acceleration")
    assert truth.summary["commands"] > 5000 and set(a) == set(b)
    # before: 6597 of 14740 samples apart, by up to 0.24 m/s; fcd.csv's speeds have two decimals
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= 0.01 + 1e-9
