"""`sumo_attacks.attach` over the life of the user's simulation: which connection it takes, what it
does when the simulation is closed or replaced under it, steps it cannot see, vehicles already on the
road, attachments that can do nothing, and what the online metrics read.

Each case runs the user's script in a child process (libsumo holds one simulation per process and
keeps its step listeners across simulations; traci's connections are process-wide).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.sumo

HEAD = textwrap.dedent(
    """
    import json, logging, sys
    import {module} as traci
    import sumo_attacks
    cfg = sys.argv[1]
    CMD = ["sumo", "-c", cfg, "--collision.action", "warn", "--collision.mingap-factor", "0", "--seed", "7", "--no-step-log"]
    def until(t):
        while traci.simulation.getTime() < t - 1e-9:
            traci.simulationStep()
    def result(**values):
        print("RESULT " + json.dumps(values), flush=True)
    """
)


def _script(body: str, module: str, *args: str) -> tuple[dict, str]:
    """Run HEAD + body in a child; (its RESULT, its stderr: SUMO's and the package's log lines)."""
    code = HEAD.format(module=module) + textwrap.dedent(body)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300,
                          stdin=subprocess.DEVNULL, env=env)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stderr[-3000:]
    return json.loads(lines[-1][len("RESULT "):]), proc.stderr


ATTACK = 'attack="ba", params={"hidden": 2}, targets="fraction:0.5,type:acc", seed=7'

# --------------------------------------------------------------------------- B: traci's current connection

LABELS = f"""
traci.start(CMD)                      # labelled "default"
traci.start(CMD, label="sim2")        # traci is now switched to sim2
a = sumo_attacks.attach(traci, {ATTACK}, windows=[(20, 40)])
until(40)                             # steps sim2 only
two = dict(steps=a.engine.steps, attacked=a.attacked)
a.detach(); traci.close(); traci.switch("default"); traci.close()
traci.start(CMD, label="only")        # no connection labelled "default"
b = sumo_attacks.attach(traci, {ATTACK}, windows=[(20, 40)])
until(40)
result(two=two, only=dict(steps=b.engine.steps, attacked=b.attacked))
b.detach(); traci.close()
"""


def test_attach_takes_traci_s_current_connection_not_the_default_one(highway):
    got, err = _script(LABELS, "traci", str(highway))
    for case in ("two", "only"):
        assert got[case]["steps"] == 400, (case, got[case], err[-2000:])  # 40 s of 0.1 s steps, on the stepped simulation
        assert got[case]["attacked"], (case, got[case])

# --------------------------------------------------------------------------- A: a simulation closed or replaced under it


STALE = f"""
def speeds_at(t):
    until(t)
    return {{vid: traci.vehicle.getSpeed(vid) for vid in traci.vehicle.getIDList()}}
traci.start(CMD); plain = speeds_at(60); traci.close()
traci.start(CMD)
a = sumo_attacks.attach(traci, {ATTACK}, windows=[(20, 60)])
attacked = speeds_at(50); traci.close()            # no detach(): libsumo keeps the listener
steps = a.engine.steps
traci.start(CMD); second = speeds_at(60); traci.close()
result(steps=steps, steps_after=a.engine.steps, attacked=a.attacked, same=plain == second)
"""


def test_a_listener_left_behind_does_not_attack_the_next_libsumo_simulation(highway):
    got, err = _script(STALE, "libsumo", str(highway))
    assert got["attacked"] and got["steps"] == 500
    assert got["steps_after"] == got["steps"], "the listener ran in the second simulation"
    assert got["same"], "the second, plain simulation was attacked"
    assert err.count("stops: the simulation's clock went back from 50 s to 0.1 s") == 1, err[-2000:]


CLOSE_FIRST = f"""
a = None
traci.start(CMD)
a = sumo_attacks.attach(traci, {ATTACK}, windows=[(20, 100)], out=sys.argv[2])
until(60)
attacked = a.attacked
traci.close()
a.detach()                              # after close: nothing to hand back, the outputs from what was recorded
result(attacked=attacked, stopped=a.engine.stopped)
"""


@pytest.mark.parametrize("module", ["libsumo", "traci"])
def test_detach_after_close_writes_the_outputs_without_a_word_to_sumo(highway, tmp_path, module):
    out = tmp_path / "out"
    got, err = _script(CLOSE_FIRST, module, str(highway), str(out))
    assert got["attacked"] and got["stopped"] == "the simulation was closed before detach()"
    assert "Traceback" not in err and "Cannot remove unknown listener" not in err and "Error" not in err, err[-2000:]
    record = json.loads((out / "run.json").read_text())
    assert record["sumo_version"].startswith("SUMO ") and record["end_s"] == 60.0 and record["attacked"] == got["attacked"]
    assert record["stopped"] == got["stopped"]
    rows = (out / "metrics.csv").read_text().splitlines()
    assert len(rows) == 4 and rows[2].split(",")[1] == "during"


# --------------------------------------------------------------------------- C: simulationStep(t) with a target time

JUMPS = f"""
a = sumo_attacks.attach(traci, {ATTACK}, windows=[(20, 60)], out=sys.argv[2])
until(1.0)                                         # ten single steps
before = a.engine.steps
traci.simulationStep(traci.simulation.getTime())   # a time not after now (and not 0): SUMO makes no step
no_step = a.engine.steps - before
while traci.simulation.getTime() < 60 - 1e-9:
    traci.simulationStep(traci.simulation.getTime() + 1.0)   # ten 0.1 s steps per call
a.detach()
result(no_step=no_step, steps=a.engine.steps, unseen=a.engine.unseen_steps)
traci.close()
"""


@pytest.mark.parametrize("module", ["libsumo", "traci"])
def test_steps_inside_a_simulation_step_jump_are_counted_and_said_once(highway, tmp_path, module):
    out = tmp_path / "out"
    got, err = _script("traci.start(CMD)\n" + JUMPS, module, str(highway), str(out))
    assert got["no_step"] == 0
    assert got["steps"] == 10 + 59 and got["unseen"] == 59 * 9, got
    assert err.count("advanced SUMO 10 steps (1 s to 2 s) in one call") == 1, err[-2000:]
    assert err.count("the attack acts once per simulationStep call") == 1
    assert json.loads((out / "run.json").read_text())["unseen_steps"] == 59 * 9

# --------------------------------------------------------------------------- D: vehicles already driving at attach

MIDRUN = f"""
from sumo_attacks.core.targets import parse_targets
traci.start(CMD)
until(30)
driving = {{vid: traci.vehicle.getTypeID(vid) for vid in traci.vehicle.getIDList()}}
by_ids = sumo_attacks.attach(traci, attack="ava", params={{"form": "sin"}}, targets="ids:f.5,f.30", windows=[(35, 60)], seed=1)
drawn = sumo_attacks.attach(traci, {ATTACK}, windows=[(35, 60)])
until(60)
spec = parse_targets("fraction:0.5,type:acc", 7)
result(f5_driving="f.5" in driving, f30_driving="f.30" in driving, by_ids=by_ids.attacked,
       expected=sorted(v for v, t in driving.items() if spec.matches(v, t)), drawn=drawn.targeted, drawn_attacked=drawn.attacked)
by_ids.detach(); drawn.detach(); traci.close()
"""


def test_vehicles_already_driving_at_attach_are_targets_like_departing_ones(highway):
    got, err = _script(MIDRUN, "libsumo", str(highway))
    assert got["f5_driving"] and not got["f30_driving"]
    assert got["by_ids"] == ["f.30", "f.5"], got  # one driving at attach, one departing after it
    driving_drawn = [v for v in got["drawn"] if v in got["expected"]]
    assert got["expected"] and driving_drawn == got["expected"], got  # the same seeded draw for the ones driving
    assert set(got["expected"]) <= set(got["drawn_attacked"])  # and attacked in the window (2 km: still on the road at 35 s)

# --------------------------------------------------------------------------- G: the online metrics read only targets still driving

FLOOD = """
traci.start(CMD)
a = sumo_attacks.attach(traci, attack="truth", targets="ids:f.0,t.0", windows=[(20, 250)], seed=3, out=sys.argv[2])
arrived = {}
while traci.simulation.getTime() < 110 - 1e-9:
    traci.simulationStep()
    for vid in traci.simulation.getArrivedIDList():
        arrived[vid] = traci.simulation.getTime()
a.detach()
result(arrived={k: v for k, v in arrived.items() if k in ("f.0", "t.0")}, targeted=a.targeted)
traci.close()
"""


def test_the_online_metrics_ask_sumo_about_no_vehicle_that_has_arrived(highway, tmp_path):
    out = tmp_path / "out"
    got, err = _script(FLOOD, "traci", str(highway), str(out))
    assert got["targeted"] == ["f.0", "t.0"] and set(got["arrived"]) == {"f.0", "t.0"}  # both arrive long before 110 s
    assert max(got["arrived"].values()) < 100
    unknown = [line for line in err.splitlines() if "is not known" in line]
    assert not unknown, f"{len(unknown)} lines, e.g. {unknown[:2]}"
    rows = {r.split(",")[1]: r.split(",") for r in (out / "metrics.csv").read_text().splitlines()[1:]}
    assert rows["during"][8] == "2"  # both measured while they drove

# --------------------------------------------------------------------------- E: attachments that can do nothing; phases within the run

IDLE = f"""
import sumo_attacks.core.errors
traci.start(CMD)
ids = sumo_attacks.attach(traci, attack="ba", targets="ids:nope1,f.3", windows=[(20, 50)], seed=1)
types = sumo_attacks.attach(traci, attack="ba", targets="type:NOPE", windows=[(20, 50)], seed=1)
late = sumo_attacks.attach(traci, {ATTACK}, windows=[(200, 300)], out=sys.argv[2])   # after the end of what is run
until(100)
try:
    sumo_attacks.attach(traci, {ATTACK}, windows=[(20, 50)])
    past = None
except sumo_attacks.core.errors.ConfigError as exc:
    past = str(exc)
gone = sumo_attacks.attach(traci, attack="ba", targets="ids:f.0", windows=[(100, 300)], seed=1)  # f.0 left at about 67 s
for a in (ids, types, late, gone):
    a.detach()
result(past=past, ids=ids.attacked, late_targeted=len(late.targeted))
traci.close()
"""


def test_attachments_that_can_do_nothing_say_so(highway, tmp_path):
    out = tmp_path / "out"
    got, err = _script(IDLE, "libsumo", str(highway), str(out))
    assert got["past"] == ("attach: windows: 20:50: every window ended before attach was called at 100 s, "
                           "so the attack could never act")
    assert got["ids"] == ["f.3"]
    assert err.count("vehicle(s) nope1 never appeared between 0 s and 100 s\n") == 1, err[-2000:]
    # attached later, it cannot tell a target that had already left from one that never came: it says both
    assert err.count("vehicle(s) f.0 never appeared between 100 s and 100 s (or left before attach was called at 100 s)") == 1
    assert err.count("attach(targets='type:NOPE'): no vehicle matched the targets between 0 s and 100 s") == 1
    assert got["late_targeted"] > 0
    assert err.count("none attacked: none drove while a window (200:300) was open") == 1
    # the late attachment's phases: within what it observed (0 to its last step, 100 s), the empty ones not valid
    rows = [r.split(",") for r in (out / "metrics.csv").read_text().splitlines()[1:]]
    assert [(r[1], float(r[2]), float(r[3])) for r in rows] == [("pre", 0.0, 100.1), ("during", 100.1, 100.1),
                                                                 ("post", 100.1, 100.1)]
    assert int(rows[0][8]) > 0 and [(r[8], r[9]) for r in rows[1:]] == [("0", "false"), ("0", "false")]
