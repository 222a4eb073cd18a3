"""A speed limit that drops below a car's speed on its own lane (a variable speed sign): SUMO's Krauss
brakes toward it at its decel, its IDM as its own model brakes toward its desired speed, at most at
its emergency deceleration; so does the commanded truth (sumo/own_model.py follow_speed, the sign's
step foreseen; run/controller.py: safe speed off at the emergency deceleration).

Before, the command took the new limit at once, floored only at the emergency deceleration: a Krauss
car at 30 m/s on a lane whose sign switched to 8 m/s braked at 9 m/s2 where plain SUMO's brakes at
4.5, and on a two-lane road with mixed flows the cars behind it collided where plain SUMO's did not.
An IDM car was commanded for the old limit in the step the sign switched (the plug-in runs before
SUMO runs the sign's step), and SUMO's own safe speed for the new limit, which the command left on,
stopped it from 29.91 to 0.65 m/s in one step (-58.5 m/s2; plain SUMO: 25.41, -9).
"""

from __future__ import annotations

import pytest

from fcd_samples import plain_and_commanded_truth
from generated_nets import netconvert_net, write_sumocfg

pytestmark = pytest.mark.sumo


FCD_ROUNDING_MPS = 0.01 + 1e-9  # fcd.csv's speeds have two decimals


def _road_with_a_sign(tmp_path, model: str, steps: str, vclass: str = "passenger", steps_file: str = "",
                      inline: str = ""):
    """Two 1 km edges at 30 m/s (a truck's limit on them 20: an edge type's restriction), a car (or truck)
    every 10 s, a sign on the second edge (its steps in a file of their own, steps_file, relative to the
    additional file, when given, and `inline` steps in the sign itself); plain SUMO's and the commanded truth's (speed, acceleration) samples."""
    (tmp_path / "n.typ.xml").write_text('<types><type id="t" numLanes="1" speed="30" priority="1">'
                                        '<restriction vClass="truck" speed="20"/></type></types>')
    netconvert_net(tmp_path, "n", '<node id="A" x="0" y="0"/><node id="B" x="1000" y="0"/><node id="C" x="2000" y="0"/>',
                   '<edge id="AB" from="A" to="B" type="t"/><edge id="BC" from="B" to="C" type="t"/>', "-t", "n.typ.xml")
    (tmp_path / "r.rou.xml").write_text(f'<routes><vType id="car" carFollowModel="{model}" vClass="{vclass}" sigma="0" '
                                        'speedDev="0"/><route id="r" edges="AB BC"/>'
                                        '<flow id="f" type="car" route="r" begin="0" end="150" period="10" departSpeed="max"/></routes>')
    if steps_file:
        (tmp_path / "add" / steps_file).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "add" / steps_file).write_text(f"<vss>{steps}</vss>")
        sign = f'<variableSpeedSign id="vss" lanes="BC_0" file="{steps_file}">{inline}</variableSpeedSign>'
    else:
        sign = f'<variableSpeedSign id="vss" lanes="BC_0">{steps}</variableSpeedSign>'
    (tmp_path / "add").mkdir(exist_ok=True)
    (tmp_path / "add" / "vss.add.xml").write_text(f"<additional>{sign}</additional>")
    cfg = write_sumocfg(tmp_path, "n.net.xml", "r.rou.xml", 250, additional="add/vss.add.xml", step_length_s=0.5)
    settings = {"sumocfg": str(cfg), "targets": "fraction:1", "window": "0:240", "seed": 1}
    truth, a, b = plain_and_commanded_truth(settings, tmp_path, "vehicle_acceleration")
    assert len(truth.attacked) == 15 and truth.summary["commands"] > 1900
    assert set(a) == set(b)
    return a, b


@pytest.mark.parametrize("model, hardest_mps2", [("Krauss", -4.5), ("IDM", -9.0)])
def test_commanded_cars_brake_for_a_lower_speed_sign_as_plain_sumo(tmp_path, model, hardest_mps2):
    a, b = _road_with_a_sign(tmp_path, model, '<step time="100" speed="8"/>')
    # plain SUMO's Krauss brakes for the sign at decel, its IDM at its emergency deceleration (its own model
    # would brake harder: SUMO caps it there)
    assert min(acc for _, acc in a.values()) == pytest.approx(hardest_mps2)
    assert min(acc for _, acc in b.values()) >= hardest_mps2 - 1e-6  # before, IDM: -58.5 m/s2
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= FCD_ROUNDING_MPS  # before: 4.5 m/s apart (Krauss), 24.8 (IDM)


def test_a_mild_drop_a_step_sumo_skips_and_a_rise_are_driven_as_plain_sumo(tmp_path):
    """IDM. A drop from 30 to 28 m/s, which plain SUMO's IDM cars take in one step (-3.82 m/s2): without the
    sign's step foreseen, SUMO's own model was asked for the old limit and the command stayed at 29.91. A
    step at 50.25 s is no step's start: SUMO never runs it (measured, 1.28), so neither may the plug-in
    set it. The rise back to 30 at 180 s."""
    a, b = _road_with_a_sign(tmp_path, "IDM", '<step time="50.25" speed="8"/><step time="100" speed="28"/>'
                                              '<step time="180" speed="30"/>')
    slowest = min(acc for _, acc in a.values())
    assert -4.5 < slowest < -0.5  # plain SUMO brakes for the drop to 28 and skips the step to 8
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= FCD_ROUNDING_MPS


def test_a_trucks_own_lower_limit_holds_under_the_sign(tmp_path):
    """A truck's limit on the lanes is 20 m/s (its vClass's speed there), under the lanes' 30. A sign down to 25
    leaves it 20, then down to 8 and up to 40: 8, then 20 again (SUMO's allowed speed for the truck under the
    new limit, which the plug-in asks of SUMO once it has set the limit)."""
    a, b = _road_with_a_sign(tmp_path, "Krauss", '<step time="100" speed="25"/><step time="130" speed="8"/>'
                                                 '<step time="160" speed="40"/>', vclass="truck")
    assert max(speed for speed, _ in a.values()) == pytest.approx(20.0)
    assert min(acc for _, acc in a.values()) == pytest.approx(-4.0)  # a truck's decel (SUMO's vClass default)
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= FCD_ROUNDING_MPS


def test_a_sign_over_a_queue_at_a_red_light_brakes_no_harder_than_plain_sumo(tmp_path):
    """IDM and Krauss cars queue at a light; a sign drops the lane to 5 m/s while they are at 12 to 15 m/s behind
    slowing leaders. Plain SUMO's IDM cars brake at their emergency deceleration (9 m/s2). The light's stop rule
    asked the commanded ones for less than that, under safe speed: 20 to 28 m/s2 (SUMO's own safe speed, not
    clamped). Now a command below the emergency deceleration's speed is that speed, with safe speed off."""
    netconvert_net(tmp_path, "n", '<node id="A" x="0" y="0"/><node id="B" x="1000" y="0"/>'
                   '<node id="C" x="2000" y="0" type="traffic_light"/><node id="D" x="3000" y="0"/>'
                   '<node id="E" x="2000" y="500"/><node id="F" x="2000" y="-500"/>',
                   '<edge id="a" from="A" to="B" numLanes="1" speed="30"/><edge id="b" from="B" to="C" numLanes="1" speed="30"/>'
                   '<edge id="c" from="C" to="D" numLanes="1" speed="30"/><edge id="ec" from="E" to="C" numLanes="1" speed="15"/>'
                   '<edge id="cf" from="C" to="F" numLanes="1" speed="15"/>')
    (tmp_path / "r.rou.xml").write_text(
        '<routes><vType id="idm" carFollowModel="IDM" sigma="0" speedDev="0"/><vType id="krauss" sigma="0" speedDev="0"/>'
        '<route id="r" edges="a b c"/><route id="rx" edges="ec cf"/>'
        '<flow id="f0" type="idm" route="r" begin="0" end="250" period="3" departSpeed="max"/>'
        '<flow id="f1" type="krauss" route="r" begin="1" end="250" period="3" departSpeed="max"/>'
        '<flow id="x" type="krauss" route="rx" begin="0" end="250" period="6" departSpeed="max"/></routes>')
    (tmp_path / "vss.add.xml").write_text('<additional><variableSpeedSign id="s" lanes="b_0"><step time="200" speed="5"/>'
                                          '<step time="210" speed="3"/><step time="240" speed="30"/></variableSpeedSign></additional>')
    cfg = write_sumocfg(tmp_path, "n.net.xml", "r.rou.xml", 350, additional="vss.add.xml", step_length_s=0.5)
    settings = {"sumocfg": str(cfg), "targets": "fraction:0.3", "window": "0:350", "seed": 1}
    truth, a, b = plain_and_commanded_truth(settings, tmp_path, "vehicle_acceleration")
    assert truth.summary["commands"] > 5000 and set(a) == set(b)
    assert min(acc for _, acc in a.values()) == pytest.approx(-9.0)
    assert min(acc for _, acc in b.values()) >= -9.0 - 1e-6  # before: -28.01
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= FCD_ROUNDING_MPS  # before: 9.5 m/s apart


def test_a_signs_steps_in_a_file_of_their_own_are_foreseen(tmp_path):
    """A sign whose steps are in a `file` (relative to the additional file, as SUMO reads it): foreseen as
    inline steps are (before, not read: the IDM cars were stopped by SUMO's own safe speed for the new limit
    in one step, as in the first test before its fix). The sign also has a step of its own, a drop to 25 m/s
    at 60 s, which SUMO ignores when the sign has a file (measured, 1.26 and 1.28): the plug-in, had it set
    that limit early, would have held the lane at 25 until the file's step."""
    a, b = _road_with_a_sign(tmp_path, "IDM", '<step time="100" speed="8"/>', steps_file="steps/vss.xml",
                             inline='<step time="60" speed="25"/>')
    assert min(acc for _, acc in a.values()) == pytest.approx(-9.0)
    assert max(speed for (_, t), (speed, _) in a.items() if 70.0 < float(t) < 100.0) == pytest.approx(30.0, abs=0.1)
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= FCD_ROUNDING_MPS


@pytest.mark.parametrize("model", ["Krauss", "IDM"])
def test_a_step_without_a_speed_gives_the_lane_its_own_speed_back_as_foreseen(tmp_path, model):
    """A sign's step without a speed sets the lane's own speed (the net's) again: foreseen as any other step
    (before, the commanded cars took it one step late: 3.55 m/s apart, Krauss)."""
    a, b = _road_with_a_sign(tmp_path, model, '<step time="80" speed="10"/><step time="140"/><step time="200" speed="15"/>')
    assert max(speed for speed, _ in a.values()) == pytest.approx(30.0, abs=0.1)  # the lane's own 30 m/s again after 140 s
    assert max(abs(a[k][0] - b[k][0]) for k in a) <= FCD_ROUNDING_MPS
