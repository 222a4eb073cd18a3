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
    CMD = ["sumo", "-c", cfg, "--collision.action", "warn", "--collision.mingap-factor", "0", "--seed", "7"]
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
