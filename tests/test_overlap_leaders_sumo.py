"""The leader SUMO's own model follows where getLeader drops it (sumo_attacks/sumo/overlap_leaders.py).

A leader P stands in a junction with its tail still on the approach lane AB_0, and a follower F
comes up behind it. SUMO's own model of F follows P at the true gap, also once the gap (bumper to
bumper less minGap) is negative: a W99 car creeps into minGap. TraCI's getLeader then reports no
leader where F's route ends on AB or turns another way, and a gap of 0 where F's route goes on
through P's internal lane. Without a leader the commanded F saw a free road and drove into P.

Each case runs in a child process (libsumo holds one simulation per process).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from generated_nets import netconvert_net, sumo_release

pytestmark = pytest.mark.sumo

SCRIPT = textwrap.dedent(
    """
    import json, sys
    import libsumo as t
    import sumo_attacks
    from sumo_attacks.sumo.session import SumoSession
    net, route, model, mode, hold_m, forced = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], float(sys.argv[5]), sys.argv[6] == "1"
    with open("r.rou.xml", "w") as f:
        f.write('<routes><vType id="lead" sigma="0" speedDev="0"/>'
                f'<vType id="fol" carFollowModel="{model}" sigma="0" speedDev="0"/>'
                '<route id="on" edges="AB BC"/><route id="right" edges="AB BE"/><route id="end" edges="AB"/>'
                f'<vehicle id="P" type="lead" route="on" depart="0"/><vehicle id="F" type="fol" route="{route}" depart="4"/></routes>')
    t.start(["sumo", "-n", net, "-r", "r.rou.xml", "--no-step-log", "true", "--no-warnings", "true", "--step-length", "0.5",
             "--collision.action", "warn", "--collision.mingap-factor", "0"])
    attached = sumo_attacks.attach(t, attack="truth", targets="ids:F", windows=[(0, 200)], seed=7,
                                   command_truth=True) if mode == "attach" else None
    session = SumoSession.adopt(t) if mode in ("perceive", "late") else None
    held, collisions, rows = False, 0, []
    while t.simulation.getTime() < 90:
        t.simulationStep()
        collisions += len(t.simulation.getCollisions())
        ids = t.vehicle.getIDList()
        if "P" in ids and not held:
            lane = t.vehicle.getLaneID("P")
            if lane == "AB_0" and t.vehicle.getLanePosition("P") > 100:
                t.vehicle.setSpeed("P", 1.0)  # creep into the junction, to stop hold_m into it
            elif lane.startswith(":") and t.vehicle.getLanePosition("P") >= hold_m:
                t.vehicle.setSpeed("P", 0.0)
                held = True
        if "F" not in ids or not held:
            if session is not None and "F" in ids and mode != "late":
                session.begin_step()
                session.perceive("F", 1, 1000.0)  # read every step, as the controller does
            continue
        if forced:  # driven up to P at 1 m/s, whatever its model says
            t.vehicle.setSpeedMode("F", 0)
            t.vehicle.setSpeed("F", 1.0)
        f_lane, f_pos = t.vehicle.getLaneID("F"), t.vehicle.getLanePosition("F")
        if f_lane != "AB_0":
            break
        back = t.lane.getLength("AB_0") + t.vehicle.getLanePosition("P") - t.vehicle.getLength("P")
        row = [t.simulation.getTime(), f_pos, t.vehicle.getSpeed("F"), back - f_pos]
        if mode == "late" and back - f_pos > 2.2:
            continue  # first read with F already within minGap of P
        if session is not None:
            session.begin_step()
            chain = session.perceive("F", 1, 1000.0).chain
            row += [chain[1].vehicle_id if len(chain) > 1 else "", chain[0].gap_m]
        rows.append(row)
        if forced and back - f_pos < 0.3:
            break
    if attached is not None:
        attached.detach()
    print("RESULT " + json.dumps({"collisions": collisions, "rows": rows}))
    t.close()
    """
)


@pytest.fixture(scope="module")
def junction(tmp_path_factory) -> Path:
    """AB -> BC straight on through a priority junction B (11.2 m internal lane), or right onto BE;
    a minor road DB; 150 m edges, one lane, internal links."""
    d = tmp_path_factory.mktemp("overlap_leaders")
    return netconvert_net(
        d, "x",
        '<node id="A" x="0" y="0"/><node id="B" x="150" y="0" type="priority"/><node id="C" x="300" y="0"/>'
        '<node id="D" x="150" y="100"/><node id="E" x="150" y="-100"/>',
        '<edge id="AB" from="A" to="B" numLanes="1" speed="13.89" priority="10"/>'
        '<edge id="BC" from="B" to="C" numLanes="1" speed="13.89" priority="10"/>'
        '<edge id="DB" from="D" to="B" numLanes="1" speed="13.89" priority="1"/>'
        '<edge id="BE" from="B" to="E" numLanes="1" speed="13.89" priority="1"/>')


def _run(net: Path, route: str, model: str, mode: str, hold_m: float, forced: bool = False) -> dict:
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(net), route, model, mode, str(hold_m), "1" if forced else "0"],
                          capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL, env=env, cwd=net.parent)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stderr[-2000:]
    return json.loads(lines[-1][len("RESULT "):])


@pytest.mark.skipif(sumo_release() < (1, 28), reason="SUMO 1.26's W99 does not creep into minGap here: the case "
                                                  "does not arise (the gap tests below cover the rule)")
@pytest.mark.parametrize("route", ["end", "on"])
def test_a_commanded_w99_car_stops_behind_a_leader_whose_tail_is_on_its_lane(junction, route):
    """P stops 2 m into the junction (3 m of it still on AB). Plain SUMO's W99 follower creeps up to
    0.3 m behind it and stops; commanded with the truth every step, it drives the same trajectory
    (before the fix: no leader, or a gap of 0, and it drove into P)."""
    plain = _run(junction, route, "W99", "plain", 2.0)
    commanded = _run(junction, route, "W99", "attach", 2.0)
    assert plain["collisions"] == 0 and min(r[3] for r in plain["rows"]) < 2.5, "W99 creeps into minGap: the case to test"
    assert commanded["collisions"] == 0
    assert commanded["rows"] == plain["rows"]


@pytest.mark.parametrize("route, hold_m, mode", [
    ("end", 2.0, "perceive"),    # F's route ends on AB: getLeader reports no leader once the gap is 0 or below
    ("right", 2.0, "perceive"),  # F turns right, P went straight: no leader either
    ("on", 2.0, "perceive"),     # F goes on through P's internal lane: the negative gap is raised to 0
    ("on", 6.5, "perceive"),     # P wholly in the junction (back 1.5 m past the stop line), F within minGap of it: raised to 0
    ("end", 2.0, "late"),        # F first read when already within minGap of P
    ("right", 2.0, "late"),
])
def test_the_perceived_gap_is_the_true_one_down_to_contact(junction, route, hold_m, mode):
    """F is driven up to P at 1 m/s until 0.3 m short of it (or into the junction): at every step the
    perceived leader is P and the perceived gap (bumper to bumper) the true one, gaps below minGap included."""
    got = _run(junction, route, "Krauss", mode, hold_m, forced=True)
    rows = got["rows"]
    assert rows and min(r[3] for r in rows) < 2.5 - 0.4, "F came well within minGap (2.5 m) of P"
    for time_s, _pos, _v, true_gap, leader, gap in rows:
        assert leader == "P", (time_s, true_gap, leader, gap)
        assert gap == pytest.approx(true_gap, abs=1e-6), (time_s, true_gap, gap)
