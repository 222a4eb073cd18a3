"""`sumo_attacks.attach`: the engine plugged into a user's own TraCI loop, as SUMO's simpla is.

Each case runs in a child process: the user's script starts SUMO itself (libsumo holds one
simulation per process, traci's default connection is process-wide).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo

README_EXAMPLE = textwrap.dedent(
    """
    import json, sys
    import {module} as traci
    import sumo_attacks
    cfg, extra = sys.argv[1], sys.argv[2:]
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", *extra])
    attack = sumo_attacks.attach(traci, attack="ba", params={{"hidden": 2}}, targets="fraction:0.5,type:acc",
                                 windows=[(40, 100)], seed=7)
    while traci.simulation.getMinExpectedNumber() > 0:
        traci.simulationStep()
    attack.detach()
    print("RESULT " + json.dumps({{"attacked": attack.attacked, "collisions": attack.collisions}}))
    traci.close()
    """
)


def _script(code: str, *args: str) -> dict:
    # as in an activated venv: `sumo` on the PATH (the eclipse-sumo wheel's launcher)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300,
                          stdin=subprocess.DEVNULL, env=env)
    # SUMO's progress lines share the script's stdout and do not end in a newline: the result may follow one
    lines = [line[line.index("RESULT ") + len("RESULT "):] for line in proc.stdout.splitlines() if "RESULT " in line]
    assert proc.returncode == 0 and lines, proc.stderr[-2000:]
    return json.loads(lines[-1])


@pytest.mark.parametrize("module", ["traci", "libsumo"])
def test_the_readme_example_runs_and_matches_run_sumocfg(highway, tmp_path, module):
    """Same SUMO options, seed, targets and windows: the same vehicles taken over, the same collisions."""
    attached = _script(README_EXAMPLE.format(module=module), str(highway), "--seed", "7", "--collision.mingap-factor", "0")
    out = tmp_path / "cli"
    assert main(["run", "--sumocfg", str(highway), "--attack", "ba", "--set", "hidden=2", "--targets", "fraction:0.5,type:acc",
                 "--window", "40:100", "--seed", "7", "--no-fcd", "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    assert attached["attacked"] and attached["attacked"] == record["attacked"]
    cli_rows = (out / "collisions.csv").read_text().splitlines()[1:]
    assert attached["collisions"], "BA with a long hidden gap collides on this highway: something to compare"
    assert [f"{c['time_s']:.6f},{c['collider']},{c['victim']},{c['kind']}" for c in attached["collisions"]] == cli_rows


SUBSCRIBED = textwrap.dedent(
    """
    import json, sys
    import libsumo as traci
    import traci.constants as tc
    import sumo_attacks
    cfg, = sys.argv[1:]
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--seed", "1"])
    attack = sumo_attacks.attach(traci, attack="dpda", params={"delay_s": 2.0}, targets="ids:f.3,f.5", windows=[(20, 40)], seed=1)
    seen = {}  # vid -> times at which the user's own subscription returned its variables
    subscribed = set()
    while traci.simulation.getTime() < 60:
        traci.simulationStep()
        for vid in traci.simulation.getDepartedIDList():
            if vid in ("f.3", "f.5"):
                traci.vehicle.subscribe(vid, [tc.VAR_POSITION, tc.VAR_ANGLE])
                subscribed.add(vid)
        for vid in subscribed & set(traci.vehicle.getIDList()):
            got = traci.vehicle.getSubscriptionResults(vid)
            if tc.VAR_POSITION in got and tc.VAR_ANGLE in got:
                seen.setdefault(vid, []).append(traci.simulation.getTime())
    attack.detach()
    print("RESULT " + json.dumps({"seen": seen, "attacked": attack.attacked, "steps": attack.engine.steps}))
    traci.close()
    """
)


def test_the_users_own_subscriptions_keep_returning_before_during_and_after(highway):
    result = _script(SUBSCRIBED, str(highway))
    assert result["attacked"] == ["f.3", "f.5"]
    for vid, times in result["seen"].items():
        # every step from its departure to t = 60 s (the vehicle is still on the 2 km road), with no gap
        steps = [round(t * 10) for t in times]
        assert steps == list(range(steps[0], steps[0] + len(steps))), vid
        assert times[0] < 20 and times[-1] >= 59.9, (vid, times[0], times[-1])
    assert set(result["seen"]) == {"f.3", "f.5"}


OUT = textwrap.dedent(
    """
    import json, sys
    import libsumo as traci
    import sumo_attacks
    cfg, out = sys.argv[1:]
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--collision.mingap-factor", "0", "--seed", "7"])
    attack = sumo_attacks.attach(traci, attack="ba", params={"hidden": 1}, targets="fraction:0.5,type:acc",
                                 windows=[(40, 100)], seed=7, out=out)
    while traci.simulation.getMinExpectedNumber() > 0 and traci.simulation.getTime() < 150 - 1e-9:  # the configuration's end
        traci.simulationStep()
    attack.detach()
    print("RESULT " + json.dumps({"n": len(attack.collisions)}))
    traci.close()
    """
)


def test_out_folder_gets_collisions_metrics_and_run_json(highway, tmp_path):
    out = tmp_path / "attached"
    result = _script(OUT, str(highway), str(out))
    record = json.loads((out / "run.json").read_text())
    assert record["attached"] is True and record["collisions"] == result["n"] > 0
    assert len((out / "collisions.csv").read_text().splitlines()) == result["n"] + 1
    rows = (out / "metrics.csv").read_text().splitlines()
    assert rows[0].startswith("group,phase") and [r.split(",")[1] for r in rows[1:]] == ["pre", "during", "post"]
    during = dict(zip(rows[0].split(","), rows[2].split(",")))
    assert float(during["start_s"]) == 40.0 and float(during["end_s"]) == 100.0
    assert 0 < float(during["v_avg_mps"]) < 34 and int(during["vehicles"]) >= len(record["attacked"])
    # the steps commanded and handed to SUMO, counted as run --sumocfg counts them with the same plan (one vehicle
    # hidden: 64 steps where the corruption leaves the model's speed as the truth's; two hidden left none)
    cli = tmp_path / "cli"
    assert main(["run", "--sumocfg", str(highway), "--attack", "ba", "--set", "hidden=1", "--targets", "fraction:0.5,type:acc",
                 "--window", "40:100", "--seed", "7", "--no-fcd", "--out", str(cli)]) == 0
    counted = json.loads((cli / "run.json").read_text())
    assert record["commands"] > 0 and record["unaffected_steps"] > 0
    assert [record[k] for k in ("commands", "truthful_steps", "unaffected_steps")] == [
        counted[k] for k in ("commands", "truthful_steps", "unaffected_steps")]


@pytest.mark.parametrize("conn", [None, object(), "traci"])
def test_attach_refuses_what_is_not_a_connection(conn):
    """A ConfigError naming the argument, as every other bad argument of attach (before: a TypeError)."""
    import sumo_attacks
    from sumo_attacks.core.errors import ConfigError

    with pytest.raises(ConfigError, match=r"^attach: conn: expected the traci module, a traci.Connection or the libsumo "
                                          r"module, got (None|<object object at|'traci')") as raised:
        sumo_attacks.attach(conn, attack="ba", targets="fraction:0.1", windows=[(1, 2)])
    assert "\n" not in str(raised.value)


PLUGIN = textwrap.dedent(
    '''
    """A third-party attack: the gap it reports is always twice the truth."""
    from dataclasses import dataclass

    from sumo_attacks.attacks.base import Attack, register
    from sumo_attacks.core.perception import Perceived


    @register
    @dataclass(frozen=True)
    class DoubleGap(Attack):
        name = "double_gap"
        summary = "reports twice the true gap"
        equation = "s~ = 2 s"

        def perceive(self, now, history, onset):
            truth = Perceived.truth(now)
            return Perceived(truth.speed_mps, 2 * truth.gap_m, truth.relative_speed_mps)
    '''
)


def test_an_installed_package_registers_attacks_through_the_entry_point_group(tmp_path, highway):
    """A package on the path with a `sumo_attacks.attacks` entry point: listed, and usable in a run."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "tiny_attack.py").write_text(PLUGIN, encoding="utf-8")
    dist = site / "tiny_attack-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: tiny-attack\nVersion: 0.1\n", encoding="utf-8")
    (dist / "entry_points.txt").write_text("[sumo_attacks.attacks]\ndouble_gap = tiny_attack\n", encoding="utf-8")
    env = {**__import__("os").environ, "PYTHONPATH": f"{site}:{__import__('os').environ.get('PYTHONPATH', '')}"}
    listed = subprocess.run([sys.executable, "-m", "sumo_attacks", "attacks"], capture_output=True, text=True, env=env, timeout=120)
    assert listed.returncode == 0 and "double_gap" in listed.stdout, listed.stderr
    plain = subprocess.run([sys.executable, "-m", "sumo_attacks", "attacks"], capture_output=True, text=True, timeout=120)
    assert "double_gap" not in plain.stdout  # not installed: not there
    out = tmp_path / "run"
    ran = subprocess.run([sys.executable, "-m", "sumo_attacks", "run", "--sumocfg", str(highway), "--attack", "double_gap",
                          "--targets", "fraction:0.3,type:acc", "--window", "40:100", "--seed", "1", "--no-fcd", "--out", str(out)],
                         capture_output=True, text=True, env=env, timeout=300)
    assert ran.returncode == 0, ran.stderr
    record = json.loads((out / "run.json").read_text())
    assert record["attack"]["name"] == "double_gap" and record["attacked"]


ATTACHED_METRICS = textwrap.dedent(
    """
    import json, sys
    import libsumo as traci
    import sumo_attacks
    cfg, out = sys.argv[1:]
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--collision.mingap-factor", "0", "--seed", "7"])
    attack = sumo_attacks.attach(traci, attack="ba", params={"hidden": 2}, targets="fraction:0.5,type:acc",
                                 windows=[(40, 100)], seed=7, out=out)
    while traci.simulation.getMinExpectedNumber() > 0 and traci.simulation.getTime() < 150 - 1e-9:  # the configuration's end
        traci.simulationStep()
    attack.detach()
    print("RESULT " + json.dumps({"attacked": attack.attacked}))
    traci.close()
    """
)


def _targeted_rows(metrics: Path) -> dict[str, list[str]]:
    lines = metrics.read_text().splitlines()
    header = lines[0].split(",")
    return {r[1]: dict(zip(header, r)) for r in (line.split(",") for line in lines[1:]) if r[0] == "targeted"}


def test_attach_out_metrics_are_run_sumocfgs_within_the_fcds_rounding(highway, tmp_path):
    """attach's metrics.csv is measured online, run --sumocfg's from SUMO's FCD (speeds to 0.01 m/s,
    positions to 0.01 m): for the same simulation the same phases hold the same samples. Before, the
    online samples were stamped with SUMO's clock after the step, one step later than the FCD stamps the
    same state, and each phase boundary took one step of the other phase."""
    attached = _script(ATTACHED_METRICS, str(highway), str(tmp_path / "attached"))
    out = tmp_path / "cli"
    assert main(["run", "--sumocfg", str(highway), "--attack", "ba", "--set", "hidden=2", "--targets", "fraction:0.5,type:acc",
                 "--window", "40:100", "--seed", "7", "--out", str(out), "--", "--collision.mingap-factor", "0"]) == 0
    assert attached["attacked"] == json.loads((out / "run.json").read_text())["attacked"]
    online, from_fcd = _targeted_rows(tmp_path / "attached" / "metrics.csv"), _targeted_rows(out / "metrics.csv")
    assert set(online) == set(from_fcd) == {"pre", "during", "post"}
    for phase, row in from_fcd.items():
        got = online[phase]
        assert (got["start_s"], got["end_s"], got["vehicles"], got["valid"]) == (row["start_s"], row["end_s"], row["vehicles"], row["valid"])
        for column in ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m"):  # means of many samples: the rounding averages out
            assert abs(float(got[column]) - float(row[column])) <= 0.002, (phase, column, got[column], row[column])
        # THW counts a sample above 0.1 m/s only: one at 0.1004 m/s (0.10 in the FCD) weighs in online alone
        assert float(got["thw_mean_s"]) == pytest.approx(float(row["thw_mean_s"]), rel=0.02), phase


NOTHING_LOADED = textwrap.dedent(
    """
    import json, sys
    import libsumo, traci
    import sumo_attacks
    from sumo_attacks.core.errors import SimulationError
    cfg, = sys.argv[1:]
    said = {}

    def attach(case, conn):
        try:
            sumo_attacks.attach(conn, attack="ba", targets="fraction:0.5", windows=[(10, 50)])
            said[case] = "attached"
        except SimulationError as exc:
            said[case] = str(exc)

    attach("libsumo before start", libsumo)
    libsumo.start(["sumo", "-c", cfg])
    libsumo.simulationStep()
    libsumo.close()
    attach("libsumo after close", libsumo)
    traci.start(["sumo", "-c", cfg], label="mine")
    conn = traci.getConnection("mine")
    traci.close()
    attach("closed connection", conn)
    print("RESULT " + json.dumps(said))
    """
)


def test_attach_to_no_simulation_is_one_simulation_error(highway):
    """Before, libsumo before start or after close, and a closed traci.Connection, failed inside the
    plug-in with the backend's FatalTraCIError (reading SUMO's clock)."""
    said = _script(NOTHING_LOADED, str(highway))
    assert set(said) == {"libsumo before start", "libsumo after close", "closed connection"}
    for case, message in said.items():
        assert message.startswith("nothing to attach to: ") and "start SUMO first" in message, (case, message)
