"""`attach` leaves what the user's script set up as it was (sumo/subscriptions.py, sumo/session.py).

SUMO merges every subscription of one vehicle into one, with one parameter per variable. Before,
the plug-in unsubscribed the vehicles it let go (the user's variables went with ours when the user
had subscribed after us: 18 vehicles of a grid lost theirs while driving, and simpla, loaded after
attach, died on a missing VAR_ROAD_ID), its 1000 m look-ahead replaced a user's VAR_LEADER
distance, one attachment's let-go ended another's targets, and the hand back set speed mode 31
over the user's own. Each case runs in a child process, as in tests/test_attach_sumo.py.
"""

from __future__ import annotations

import textwrap

import pytest

from test_attach_sumo import _script

pytestmark = pytest.mark.sumo

USER_SUBSCRIBES_AFTER = textwrap.dedent(
    """
    import json, sys
    import {module} as traci
    import traci.constants as tc
    import sumo_attacks
    cfg, = sys.argv[1:]
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--seed", "1", "--no-step-log", "true"])
    attack = sumo_attacks.attach(traci, attack="ba", targets="fraction:0.5,type:acc", windows=[(20, 40)], seed=1)
    near = 20.0 if "{module}" == "libsumo" else ("d", 20.0)
    mine, lost, other_leader, samples = set(), set(), 0, 0
    while traci.simulation.getTime() < 70:
        traci.simulationStep()  # the attack's listener subscribes this step's new targets first
        for vid in traci.simulation.getDepartedIDList():
            traci.vehicle.subscribe(vid, [tc.VAR_SPEED, tc.VAR_LEADER], parameters={{tc.VAR_LEADER: near}})
            mine.add(vid)
        mine -= set(traci.simulation.getArrivedIDList())
        found = traci.vehicle.getAllSubscriptionResults()
        for vid in mine:
            got = found.get(vid) or {{}}
            if tc.VAR_SPEED not in got or tc.VAR_LEADER not in got:
                lost.add(vid)
                continue
            samples += 1
            leader = traci.vehicle.getLeader(vid, 20.0) or ("", -1.0)
            other_leader += tuple(got[tc.VAR_LEADER] or ("", -1.0))[0] != leader[0]
    attack.detach()
    print("RESULT " + json.dumps({{"lost": sorted(lost), "other_leader": other_leader, "samples": samples,
                                  "attacked": attack.attacked, "commands": attack.engine.step_counts()["commands"]}}))
    traci.close()
    """
)


@pytest.mark.parametrize("module", ["libsumo", "traci"])
def test_the_users_later_subscriptions_survive_and_keep_their_leader_distance(highway, module):
    result = _script(USER_SUBSCRIBES_AFTER.format(module=module), str(highway))
    assert result["attacked"] and result["commands"] > 0  # the attack ran on vehicles the user subscribed too
    assert result["samples"] > 5000
    assert result["lost"] == []  # before: every target the window let go lost the user's variables
    assert result["other_leader"] == 0  # before: the targets' leaders came from 1000 m while watched


SPEED_MODE = textwrap.dedent(
    """
    import json, sys
    import libsumo as traci
    import sumo_attacks
    cfg, = sys.argv[1:]
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--seed", "1", "--no-step-log", "true"])
    attack = sumo_attacks.attach(traci, attack="ba", targets="ids:f.3", windows=[(20, 40)], seed=1)
    modes = {}
    while traci.simulation.getTime() < 60:
        traci.simulationStep()
        if "f.3" in traci.simulation.getDepartedIDList():
            traci.vehicle.setSpeedMode("f.3", 30)  # the user's own (safe speed off)
        t = round(traci.simulation.getTime(), 1)
        if t in (10.0, 30.0, 50.0):
            modes[t] = traci.vehicle.getSpeedMode("f.3")
    attack.detach()
    print("RESULT " + json.dumps({"modes": modes, "commands": attack.engine.step_counts()["commands"]}))
    traci.close()
    """
)


def test_the_hand_back_restores_the_users_speed_mode(highway):
    result = _script(SPEED_MODE, str(highway))
    assert result["commands"] > 0
    assert result["modes"]["10.0"] == 30 and result["modes"]["30.0"] != 30  # the attack's own during the window
    assert result["modes"]["50.0"] == 30  # before: 31, SUMO's default


TWO_ATTACHMENTS = textwrap.dedent(
    """
    import json, sys
    import libsumo as traci
    import sumo_attacks
    cfg, with_first = sys.argv[1], sys.argv[2] == "1"
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--seed", "1", "--no-step-log", "true"])
    # the first reads every car and lets them all go at 30 s; the second attacks three of them to 80 s
    first = sumo_attacks.attach(traci, attack="truth", targets="type:acc", windows=[(20, 30)], seed=1) if with_first else None
    second = sumo_attacks.attach(traci, attack="ba", targets="ids:f.10,f.12,f.14", windows=[(20, 80)], seed=1)
    while traci.simulation.getTime() < 90:
        traci.simulationStep()
    second.detach()
    if first:
        first.detach()
    print("RESULT " + json.dumps({"counts": second.engine.step_counts(), "attacked": second.attacked,
                                  "speeds": {v: traci.vehicle.getSpeed(v) for v in sorted(traci.vehicle.getIDList())}}))
    traci.close()
    """
)


def test_one_attachment_letting_go_does_not_end_anothers_targets(highway):
    alone = _script(TWO_ATTACHMENTS, str(highway), "0")
    together = _script(TWO_ATTACHMENTS, str(highway), "1")
    assert alone["attacked"] == ["f.10", "f.12", "f.14"] and alone["counts"]["commands"] > 0
    assert together["counts"] == alone["counts"]  # `truth` commands nothing, so the second's run is the same
    assert together["speeds"] == alone["speeds"]


OUT_OVER_A_RUN = textwrap.dedent(
    """
    import json, sys
    import libsumo as traci
    import sumo_attacks
    cfg, out = sys.argv[1:]
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--seed", "1", "--no-step-log", "true"])
    attack = sumo_attacks.attach(traci, attack="ba", targets="ids:f.3", windows=[(20, 40)], seed=1, out=out)
    while traci.simulation.getTime() < 50:
        traci.simulationStep()
    attack.detach()
    print("RESULT " + json.dumps({"attacked": attack.attacked}))
    traci.close()
    """
)


def test_out_over_an_earlier_run_holds_this_run_whole_and_the_users_files(highway, tmp_path):
    """Published as a run's outputs are (run/publish.py). Before, attach wrote its three files one by
    one over the folder: the earlier run's fcd.csv and severity.csv stayed beside the new run.json."""
    out = tmp_path / "out"
    out.mkdir()
    for name in ("fcd.csv", "severity.csv", "run.json", "metrics.csv"):
        (out / name).write_text("the earlier run's\n")
    (out / "notes.txt").write_text("mine\n")
    assert _script(OUT_OVER_A_RUN, str(highway), str(out))["attacked"] == ["f.3"]
    assert sorted(p.name for p in out.iterdir()) == ["collisions.csv", "metrics.csv", "notes.txt", "run.json"]
    assert (out / "notes.txt").read_text() == "mine\n" and '"attached": true' in (out / "run.json").read_text()


def test_a_vehicle_that_left_is_not_unsubscribed(highway, tmp_path, capfd):
    """SUMO drops a vehicle's subscription when it leaves, and answered our unsubscribe of it with an
    error line of its own over traci ('The subscription to remove was not found', one per target
    that arrived); the run now only forgets it."""
    from sumo_attacks.cli import main

    assert main(["run", "--sumocfg", str(highway), "--attack", "ba", "--targets", "fraction:0.5", "--window", "5:140",
                 "--seed", "1", "--backend", "traci", "--no-fcd", "--out", str(tmp_path / "out")]) == 0
    err = capfd.readouterr().err
    assert "subscription to remove was not found" not in err, err[-500:]



USER_RESULTS = textwrap.dedent(
    """
    import json, sys
    import {module} as traci
    import traci.constants as tc
    import sumo_attacks
    cfg, attached = sys.argv[1:]
    traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--seed", "1", "--no-step-log", "true"])
    if attached == "yes":  # the truth: the same simulation as plain SUMO's, every target and its leader read
        attack = sumo_attacks.attach(traci, attack="truth", targets="fraction:0.5", windows=[(10, 60)], seed=1)
    seen = []
    while traci.simulation.getTime() < 70:
        traci.simulationStep()
        t = traci.simulation.getTime()
        for n, vid in enumerate(traci.simulation.getDepartedIDList()):
            if n % 2 == 0:  # every other vehicle, its speed for 10 s from 5 s after it departs
                traci.vehicle.subscribe(vid, [tc.VAR_SPEED], begin=t + 5, end=t + 15)
        for vid, got in sorted(traci.vehicle.getAllSubscriptionResults().items()):
            seen.append([round(t, 1), vid, sorted(got)])
    result = {{"seen": seen}}
    if attached == "yes":
        attack.detach()
        result["read"] = attack.engine.step_counts()["truthful_steps"]
    print("RESULT " + json.dumps(result))
    traci.close()
    """
)


@pytest.mark.parametrize("module", ["libsumo", "traci"])
def test_the_users_subscription_results_are_plain_sumos(highway, module):
    """Over traci the plug-in subscribed its targets and their leaders: SUMO merged them into the
    user's subscriptions, the later subscribe set the interval (the user's 10 s became the vehicle's
    whole trip), and vehicles the user never subscribed showed up among the user's results, holding
    only the plug-in's variables (a script reading its own variable from each failed with KeyError)."""
    plain = _script(USER_RESULTS.format(module=module), str(highway), "no")
    attached = _script(USER_RESULTS.format(module=module), str(highway), "yes")
    assert attached["read"] > 500  # the targets were read in every step of the window
    assert len(plain["seen"]) > 500
    assert attached["seen"] == plain["seen"]
