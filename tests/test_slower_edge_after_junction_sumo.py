"""A slower edge right after a junction: SUMO brakes for it from inside the junction, and so does the
commanded truth (sumo/own_model.py `_slower_lanes_limit`).

From inside a junction getNextLinks starts at the end of the next normal lane, so the edge the
junction leads to was not among the slower lanes ahead: once on the junction's internal lane (faster
than that edge) a commanded car sped up to the internal lane's speed and braked hard on the edge. On a
two-lane 33.33 m/s road into a 27 m/s one beside an off-ramp, SUMO's ACC cars (decel 3) entered it at
30.16 m/s and braked at 9 m/s2 ("emergency braking"), where plain SUMO's enter at 27.00.
"""

from __future__ import annotations

import pytest

from fcd_samples import plain_and_commanded_truth
from generated_nets import netconvert_net, write_sumocfg

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def slower_edge(tmp_path_factory):
    d = tmp_path_factory.mktemp("slower_edge")
    netconvert_net(d, "s", '<node id="A" x="0" y="0"/><node id="B" x="1000" y="0"/><node id="C" x="2000" y="0"/>'
                           '<node id="X" x="1700" y="-150"/>',
                   '<edge id="AB" from="A" to="B" numLanes="2" speed="33.33"/><edge id="BC" from="B" to="C" numLanes="2" speed="27"/>'
                   '<edge id="BX" from="B" to="X" numLanes="1" speed="20"/>')
    (d / "s.rou.xml").write_text(
        '<routes><vType id="acc" carFollowModel="ACC" accel="1.5" decel="3" length="4" tau="1.4" speedDev="0"/>'
        '<vType id="idm" carFollowModel="IDM" accel="1.5" decel="3" length="4" speedDev="0"/><route id="r" edges="AB BC"/>'
        '<flow id="a" type="acc" route="r" begin="0" end="60" period="10" departSpeed="max" departLane="0"/>'
        '<flow id="i" type="idm" route="r" begin="5" end="60" period="10" departSpeed="max" departLane="1"/></routes>')
    return write_sumocfg(d, "s.net.xml", "s.rou.xml", 150, step_length_s=0.1)


def test_commanded_cars_brake_for_the_slower_edge_from_inside_the_junction(slower_edge, tmp_path):
    settings = {"sumocfg": str(slower_edge), "targets": "fraction:1", "window": "0:140", "seed": 7}
    truth, a, b = plain_and_commanded_truth(settings, tmp_path, "vehicle_lane", str)
    assert len(truth.attacked) == 12 and truth.summary["commands"] > 5000
    on_bc = [k for k, (_, lane) in a.items() if lane.startswith("BC_")]
    assert on_bc and max(a[k][0] for k in on_bc) <= 27.0 + 0.1  # plain SUMO enters the slower edge at its limit (1.26: 27.09)
    assert set(a) == set(b)
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= 0.01  # the FCD's rounding; before: 3.16 m/s on BC
