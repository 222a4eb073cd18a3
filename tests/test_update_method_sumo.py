"""A vType whose actionStepLength is longer than the step switches SUMO to the ballistic update, and its
model spreads each planned speed change over the action step (sumo/update_method.py): the commanded
truth of such cars drives plain SUMO's trajectories through a turn (a slower internal lane) and back
up to the road's speed limit.

Before, the controller braked to the turn's speed in one step by the Euler formula (and kept that
deceleration to the end of the action step), and took the road's speed limit at once after the turn
(overshooting it within the action step): on a 3x3 two-lane light grid, 2547 samples beyond the cars'
decel against plain SUMO's 12 and a targeted V_avg 4.0 % below plain SUMO's.
"""

from __future__ import annotations

import pytest

from fcd_samples import speed_and
from generated_nets import netconvert_net, write_sumocfg
from sumo_attacks.run.runner import run_settings

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def corner(tmp_path_factory):
    d = tmp_path_factory.mktemp("corner")
    netconvert_net(d, "c", '<node id="A" x="0" y="0"/><node id="B" x="400" y="0"/><node id="C" x="400" y="400"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="13.89"/><edge id="BC" from="B" to="C" numLanes="1" speed="13.89"/>')
    (d / "c.rou.xml").write_text(
        '<routes><vType id="car" sigma="0" speedDev="0" actionStepLength="1.0"/><route id="r" edges="AB BC"/>'
        '<flow id="car" type="car" route="r" begin="0" end="30" period="6" departSpeed="max"/></routes>')
    return write_sumocfg(d, "c.net.xml", "c.rou.xml", 100, step_length_s=0.25)


def test_commanded_cars_spread_their_plans_over_the_action_step(corner, tmp_path):
    common = {"sumocfg": str(corner), "targets": "type:car", "window": "0:95"}
    plain = run_settings({**common, "attack": "none"}, tmp_path / "plain")
    truth = run_settings({**common, "attack": "truth", "command_truth": True}, tmp_path / "truth")
    a, b = speed_and(plain.out_dir / "fcd.csv", "vehicle_acceleration", float), speed_and(truth.out_dir / "fcd.csv", "vehicle_acceleration", float)
    assert len(truth.attacked) == 5 and truth.summary["commands"] > 1000
    assert min(s for s, _ in a.values()) < 10.0  # the turn's speed is below the road's
    assert set(a) == set(b)
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= 1e-6
    assert max(s for s, _ in b.values()) <= 13.89 + 1e-6  # the road's limit is not overshot
    assert min(acc for _, acc in b.values()) >= min(acc for _, acc in a.values()) - 1e-6
