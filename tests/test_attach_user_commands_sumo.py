"""`attach` inside a user's script that commands vehicles itself (setSpeed, slowDown, setSpeedMode,
changeTarget, setRoute, rerouteTraveltime, changeLane, setStop/resume, setMaxSpeed, moveTo, remove, add),
targets and others, before and inside a window. Each case runs in a child process (tests/test_attach_sumo.py).

Before: over libsumo the user's `vehicle.remove` of a target made every later simulationStep raise
`Vehicle '...' is not known` (libsumo does so for any subscribed vehicle removed; the attack subscribed
its targets); over traci the attack asked SUMO about the removed vehicle (SUMO printed "Could not add
subscription"); the hand back put back the speed mode of the first take over, undoing one the user set
inside the window; a speed the user set before the window was cancelled without a word; two attachments
commanding one vehicle said nothing.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from generated_nets import binary, write_sumocfg
from test_attach_sumo import _script

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def grid(tmp_path_factory) -> Path:
    """A 3x3 two-lane grid of traffic lights, randomTrips demand every 1 s for 80 s, 110 s at 0.5 s steps."""
    import sumo

    d = tmp_path_factory.mktemp("usergrid")
    subprocess.run([binary("netgenerate"), "--grid", "--grid.number", "3", "--grid.length", "150", "--default.lanenumber", "2",
                    "--default-junction-type", "traffic_light", "-o", "g.net.xml"], cwd=d, check=True, capture_output=True)
    random_trips = Path(sumo.__file__).parent / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "g.net.xml", "-b", "0", "-e", "80", "-p", "1.0", "--seed", "42",
                    "-o", "trips.xml", "--validate"], cwd=d, check=True, capture_output=True)
    return write_sumocfg(d, "g.net.xml", "trips.xml", 110)


USER_SCRIPT = textwrap.dedent(
    """
    import json, sys
    mod, cfg, attack, fcd = sys.argv[1:5]
    traci = __import__(mod)
    import sumo_attacks
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--collision.mingap-factor", "0", "--seed", "3",
                 "--no-step-log", "true", "--fcd-output", fcd])
    att = None
    if attack != "plain":
        att = sumo_attacks.attach(traci, attack=attack, targets="ids:" + ",".join(str(i) for i in range(10, 22)),
                                  windows=[(30, 70)], seed=1)
    V = traci.vehicle
    def far(vid):
        road = V.getRoadID(vid)
        for e in sorted(traci.edge.getIDList(), reverse=True):
            if not e.startswith(":") and e != road and len(traci.simulation.findRoute(road, e).edges) > 2:
                return e, list(traci.simulation.findRoute(road, e).edges)
    def stop(vid):
        e = V.getRoute(vid)[-1]
        V.setStop(vid, e, traci.lane.getLength(e + "_0") / 2, 0, 5)
    plan = {
        20: [("10", lambda v: V.setSpeed(v, 5)), ("11", lambda v: V.setSpeedMode(v, 30))],
        32: [("12", lambda v: V.slowDown(v, 2, 4)), ("13", lambda v: V.changeLane(v, 1 - V.getLaneIndex(v), 10)),
             ("14", stop), ("15", lambda v: V.setMaxSpeed(v, 7)), ("30", lambda v: V.setSpeed(v, 4))],
        35: [("16", lambda v: V.changeTarget(v, far(v)[0])), ("17", lambda v: V.setRoute(v, far(v)[1])),
             ("18", lambda v: V.rerouteTraveltime(v)), ("31", lambda v: V.changeTarget(v, far(v)[0]))],
        40: [("19", lambda v: V.moveTo(v, V.getLaneID(v), min(V.getLanePosition(v) + 5,
                                                                  traci.lane.getLength(V.getLaneID(v)) - 1))),
             ("20", lambda v: V.remove(v)), ("32", lambda v: V.remove(v))],
        50: [("14", lambda v: V.isStopped(v) and V.resume(v)), ("21", lambda v: V.setSpeedMode(v, 7))],
    }
    done = []
    while traci.simulation.getMinExpectedNumber() > 0 and traci.simulation.getTime() < 110:
        t = traci.simulation.getTime()
        for vid, command in plan.get(t, []):
            if vid in V.getIDList():
                command(vid)
                done.append(vid)
        if t == 40:  # and the leader of a target (a vehicle the attack read in the step before)
            for vid in sorted(set(V.getIDList()) & {str(i) for i in range(10, 20)}):
                lead = V.getLeader(vid, 50)
                if lead and lead[0] not in ("20", "32"):
                    V.remove(lead[0])
                    done.append("leader " + lead[0])
                    break
        if t == 45:
            first = sorted(V.getIDList())[0]
            traci.route.add("mine", V.getRoute(first)[V.getRouteIndex(first):])
            V.add("mine.0", "mine", departSpeed="max")
        traci.simulationStep()
    result = {"done": done}
    if att is not None:
        att.detach()
        result.update(attacked=att.attacked, collisions=len(att.collisions), counts=att.engine.step_counts())
    traci.close()
    print("RESULT " + json.dumps(result))
    """
)


def _user_run(grid: Path, tmp: Path, module: str, attack: str) -> tuple[dict, str]:
    fcd = tmp / f"{module}-{attack}.xml"
    result = _script(USER_SCRIPT, module, str(grid), attack, str(fcd))
    text = fcd.read_text()
    return result, text[text.index("<timestep"):]  # the header names the file and the port


@pytest.mark.parametrize("module", ["libsumo", "traci"])
def test_truth_beside_a_script_that_commands_vehicles_writes_plain_sumos_fcd(grid, tmp_path, module):
    plain, plain_fcd = _user_run(grid, tmp_path, module, "plain")
    truth, truth_fcd = _user_run(grid, tmp_path, module, "truth")
    assert "20" in plain["done"] and "14" in plain["done"] and len(plain["done"]) >= 15  # the commands ran
    assert any(done.startswith("leader ") for done in plain["done"])
    assert truth["done"] == plain["done"] and "20" in truth["attacked"]  # a target removed inside its window
    assert truth_fcd == plain_fcd  # before, libsumo: TraCIException "Vehicle '20' is not known" after the remove


@pytest.mark.parametrize("attack", ["ba", "fa"])
def test_attacks_beside_the_users_route_changes_and_removals_run_and_detach(grid, tmp_path, attack):
    result, _ = _user_run(grid, tmp_path, "libsumo", attack)
    assert result["counts"]["commands"] > 0 and {"16", "17", "18"} <= set(result["attacked"])
    assert "20" in result["done"]  # removed inside its window; before: the next simulationStep raised


def test_over_traci_a_removed_target_is_not_asked_about(grid):
    """The script subscribes nothing, nor does the attack: SUMO has nothing to answer with an error about a
    removed vehicle. Before, the attack subscribed its targets (SUMO printed "Answered with error ... Vehicle
    '20' is not known" once per subscribed variable of a removed one), asked about the removed leader (its
    lane, from the step before) and subscribed it again ("Could not add subscription")."""
    said = _child(USER_SCRIPT, "traci", str(grid), "truth", str(grid.parent / "t.xml"))[1]
    assert "Could not add subscription" not in said
    assert "Answered with error" not in said and "Error! Vehicle" not in said, said[-800:]

HAND_BACK = textwrap.dedent(
    """
    import json, logging, sys
    import libsumo as traci
    import sumo_attacks
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    cfg, case = sys.argv[1:]
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--seed", "3", "--no-step-log", "true"])
    a = sumo_attacks.attach(traci, attack="truth", command_truth=True, targets="ids:4,9,3", windows=[(30, 60)], seed=1)
    b = None
    if case == "two":
        b = sumo_attacks.attach(traci, attack="truth", command_truth=True, targets="ids:9,4", windows=[(40, 50)], seed=1)
    probes = {}
    while traci.simulation.getTime() < 70:
        t = traci.simulation.getTime()
        if t == 20:
            traci.vehicle.setSpeed("3", 5)  # the user's, before the window
        if t == 45:
            traci.vehicle.setSpeedMode("9", 7)  # the user's, inside the window
        traci.simulationStep()
        if traci.simulation.getTime() in (40.0, 65.0):
            probes[traci.simulation.getTime()] = {v: traci.vehicle.getSpeedMode(v) for v in ("4", "9", "3")}
    if b is not None:
        b.detach()
    a.detach()
    again = sumo_attacks.attach(traci, attack="truth", command_truth=True, targets="ids:4,9,3", windows=[(70, 100)])
    while traci.simulation.getTime() < 75:
        traci.simulationStep()
    again.detach()
    print("RESULT " + json.dumps({"probes": probes, "again": again.engine.step_counts()["commands"],
                                  "modes": {v: traci.vehicle.getSpeedMode(v) for v in ("4", "9", "3")}}))
    traci.close()
    """
)


def _child(code: str, *args: str) -> tuple[dict, str]:
    """(RESULT, stdout and stderr) of a child process (tests/test_attach_sumo.py's _script, with what it said)."""
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300,
                          stdin=subprocess.DEVNULL, env=env)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stderr[-2000:]
    return json.loads(lines[-1][len("RESULT "):]), proc.stdout + proc.stderr


def _hand_back(grid: Path, case: str) -> tuple[dict, str]:
    return _child(HAND_BACK, str(grid), case)


def test_the_hand_back_keeps_a_speed_mode_the_user_set_inside_the_window(grid):
    result, _ = _hand_back(grid, "one")
    assert result["probes"]["40.0"]["9"] not in (7, 31)  # the attack's own while it commands
    assert result["probes"]["65.0"]["9"] == 7  # before: 31, the mode of the first take over
    assert result["probes"]["65.0"]["4"] == 31 and result["modes"]["9"] == 7


def test_a_speed_the_user_set_before_the_window_is_named_once(grid):
    _, said = _hand_back(grid, "one")
    lines = [line for line in said.splitlines() if "a speed your script set" in line]
    assert len(lines) == 1 and lines[0].startswith("sumo_attacks: vehicle 3 drives 5.000 m/s")  # before: silent


def test_two_attachments_commanding_one_vehicle_say_so_and_attach_again_works(grid):
    result, said = _hand_back(grid, "two")
    lines = [line for line in said.splitlines() if "by a second attachment" in line]
    assert sorted(line.split()[2] for line in lines) == ["4", "9"]  # once per vehicle; before: silent
    named = [line.split()[2] for line in said.splitlines() if "a speed your script set" in line]
    assert named == ["3"]  # the other attachment's command is not taken for the user's
    assert result["again"] > 0 and result["modes"] == {"4": 31, "9": 7, "3": 31}
