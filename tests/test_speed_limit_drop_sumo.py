"""A speed limit that drops below a car's speed on its own lane (a variable speed sign): SUMO's Krauss
brakes toward it at its decel, and so does the commanded truth (sumo/own_model.py follow_speed).

Before, the command took the new limit at once, floored only at the emergency deceleration: a car
at 30 m/s on a lane whose sign switched to 8 m/s braked at 9 m/s2 where plain SUMO's brakes at 4.5,
and on a two-lane road with mixed flows the cars behind it collided where plain SUMO's did not.
"""

from __future__ import annotations

import pytest

from fcd_samples import plain_and_commanded_truth
from generated_nets import netconvert_net, write_sumocfg

pytestmark = pytest.mark.sumo


def test_commanded_cars_brake_for_a_lower_speed_sign_at_decel(tmp_path):
    netconvert_net(tmp_path, "n", '<node id="A" x="0" y="0"/><node id="B" x="1000" y="0"/><node id="C" x="2000" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="30"/><edge id="BC" from="B" to="C" numLanes="1" speed="30"/>')
    (tmp_path / "r.rou.xml").write_text('<routes><vType id="car" sigma="0" speedDev="0"/><route id="r" edges="AB BC"/>'
                                        '<flow id="f" type="car" route="r" begin="0" end="150" period="10" departSpeed="max"/></routes>')
    (tmp_path / "vss.add.xml").write_text('<additional><variableSpeedSign id="vss" lanes="BC_0"><step time="100" speed="8"/>'
                                          '</variableSpeedSign></additional>')
    cfg = write_sumocfg(tmp_path, "n.net.xml", "r.rou.xml", 250, additional="vss.add.xml", step_length_s=0.5)
    settings = {"sumocfg": str(cfg), "targets": "fraction:1", "window": "0:240", "seed": 1}
    truth, a, b = plain_and_commanded_truth(settings, tmp_path, "vehicle_acceleration")
    assert len(truth.attacked) == 15 and truth.summary["commands"] > 3000
    assert min(acc for _, acc in a.values()) == pytest.approx(-4.5)  # plain SUMO's Krauss brakes for the sign at decel
    assert set(a) == set(b)
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= 1e-6  # before: 4.5 m/s apart, braking at 9 m/s2
