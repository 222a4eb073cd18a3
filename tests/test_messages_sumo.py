"""`--messages veremi` on short ring runs: the logs' layout, labels, and `detect` agreeing with `--detect`."""

import csv
import gzip
import json
from pathlib import Path

import pytest

from sumo_attacks.run.message_log import score_logs
from sumo_attacks.run.runner import run_settings

pytestmark = pytest.mark.sumo

TYPE2_KEYS = {"type", "rcvTime", "pos", "pos_noise", "spd", "spd_noise", "acl", "acl_noise", "hed", "hed_noise"}
TYPE3_KEYS = TYPE2_KEYS | {"sendTime", "sender", "senderPseudo", "messageID", "gap", "ownSpd"}
TYPE4_KEYS = (TYPE3_KEYS - {"rcvTime"}) | {"attackerType", "receiver", "forced"}
WINDOW = (20.0, 40.0)


def _run(tmp_path, attack, rate_hz=10.0, **params):
    out = tmp_path / attack
    settings = {"scenario": "paper-IV", "attack": attack, "window": f"{WINDOW[0]:g}:{WINDOW[1]:g}",
                "simulation.duration_s": 50.0, "phases.pre": [10.0, 20.0], "phases.during": [20.0, 40.0],
                "phases.post": [40.0, 50.0], "detection": True, "messages": "veremi", "message_rate_hz": rate_hz, **params}
    return run_settings(settings, out), out


def _lines(path):
    if not path.is_file() and Path(str(path) + ".gz").is_file():  # --messages veremi-gz
        return [json.loads(line) for line in gzip.decompress(Path(str(path) + ".gz").read_bytes()).decode().splitlines()]
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def dpda(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("msg"), "dpda", delay_s=6.0)


def test_logs_parse_with_documented_keys_and_labels(dpda):
    result, out = dpda
    folder = out / "messages"
    truth = {r["messageID"]: r for r in _lines(folder / "traceGroundTruthJSON-0.json")}
    assert all(set(r) >= TYPE4_KEYS and r["type"] == 4 for r in truth.values())
    targets = set(result.attacked)
    assert targets  # the scenario's targets were taken over
    seen = 0
    for trace in folder.glob("traceJSON-*.json"):
        receiver = trace.name.split("-")[1]
        for r in _lines(trace):
            assert r["type"] in (2, 3)
            assert set(r) == (TYPE2_KEYS if r["type"] == 2 else TYPE3_KEYS)
            if r["type"] == 3:
                seen += 1
                gt = truth[r["messageID"]]  # every type 3 record has its ground truth
                assert gt["receiver"] == receiver and gt["sender"] == r["sender"]
                manipulated = receiver in targets and WINDOW[0] - 1e-9 <= r["rcvTime"] < WINDOW[1] - 1e-9
                assert gt["attackerType"] == (20 if manipulated else 0), (receiver, r["rcvTime"])
    assert seen == len(truth)
    rows = list(csv.DictReader(open(folder / "consequences.csv")))
    assert {int(r["messageID"]) for r in rows} == set(truth)
    severity = list(csv.DictReader(open(out / "severity.csv")))[0]
    assert severity["deviated"] == "true" and float(severity["peak_decel_mps2"]) > 0


def _in_run_tpr(out):
    return {r["detector"]: float(r["tpr"]) for r in csv.DictReader(open(out / "detection_summary.csv"))}


# at the step rate (30 Hz) the logs hold the in-run detectors' very stream; at 10 Hz the detectors
# see every third sample (FA's residual then sums too little: 2 of 3 targets, against 3 in-run)
@pytest.mark.parametrize("attack, params, rate_hz", [("dpda", {"delay_s": 6.0}, 10.0), ("ba", {}, 10.0), ("fa", {}, 30.0)])
def test_detect_over_logs_reproduces_in_run_tpr(tmp_path, attack, params, rate_hz):
    _, out = _run(tmp_path, attack, rate_hz, **params)
    in_run = _in_run_tpr(out)
    over_logs = {r["detector"]: r["tpr"] for r in score_logs([out]) if r["detector"] in in_run}
    assert set(over_logs) == set(in_run)
    for name, tpr in in_run.items():
        assert over_logs[name] == pytest.approx(tpr, abs=0.01), name


def test_baseline_logs_are_all_genuine(tmp_path):
    result, out = _run(tmp_path, "none")
    truth = _lines(out / "messages" / "traceGroundTruthJSON-0.json")
    assert truth and all(r["attackerType"] == 0 for r in truth)
    assert list(csv.DictReader(open(out / "severity.csv")))[0]["severity"] == "non-effective"


ATTACHED = """
import sys
import libsumo as traci
import sumo_attacks
cfg, out = sys.argv[1:]
traci.start(["sumo", "-c", cfg, "--collision.action", "warn", "--collision.mingap-factor", "0", "--seed", "7"])
attack = sumo_attacks.attach(traci, attack="ba", params={"hidden": 2}, targets="fraction:0.3,type:acc",
                             windows=[(40, 60)], seed=7, out=out, messages="veremi-gz")
while traci.simulation.getTime() < 70:
    traci.simulationStep()
attack.detach()
traci.close()
"""


def _all_ba_inside_window(folder):
    truth = _lines(folder / "traceGroundTruthJSON-0.json")
    assert truth
    assert all(r["attackerType"] == 23 and 40 - 1e-9 <= r["sendTime"] < 60 for r in truth)
    return truth


def test_sumocfg_run_and_attach_write_logs(highway, tmp_path):
    import subprocess
    import sys

    result = run_settings({"sumocfg": str(highway), "attack": "ba", "hidden": 2, "targets": "fraction:0.3,type:acc",
                           "window": "40:60", "seed": 7, "messages": "veremi", "sumo_args": ["--end", "70"]}, tmp_path / "run")
    truth = _all_ba_inside_window(tmp_path / "run" / "messages")
    assert {r["receiver"] for r in truth} <= set(result.attacked)
    # each receiver's IDM parameters, its vType's (conftest VTYPES acc), for the residual detector; before: null
    receivers = json.loads((tmp_path / "run" / "messages" / "receivers.json").read_text())["receivers"]
    assert receivers and {json.dumps(r["idm"], sort_keys=True) for r in receivers.values()} == {json.dumps(
        {"accel_mps2": 1.5, "decel_mps2": 2.0, "delta": 4.0, "desired_speed_mps": 30.0, "min_gap_m": 2.0, "tau_s": 1.2},
        sort_keys=True)}
    proc = subprocess.run([sys.executable, "-c", ATTACHED, str(highway), str(tmp_path / "attached")], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    _all_ba_inside_window(tmp_path / "attached" / "messages")
    assert (tmp_path / "attached" / "messages" / "traceGroundTruthJSON-0.json.gz").is_file()
    assert (tmp_path / "attached" / "messages" / "consequences.csv").is_file()


def test_gzipped_logs_hold_the_plain_logs_bytes(dpda, tmp_path):
    _, out = dpda
    result, packed_out = _run(tmp_path, "dpda", delay_s=6.0, messages="veremi-gz")
    plain, packed = out / "messages", packed_out / "messages"
    names = sorted(p.name for p in plain.iterdir())
    assert sorted(p.name for p in packed.iterdir()) == [n + ".gz" if n.endswith(".json") and n != "receivers.json" else n
                                                         for n in names]
    for name in names:
        if name.endswith(".json") and name != "receivers.json":
            assert gzip.decompress((packed / (name + ".gz")).read_bytes()) == (plain / name).read_bytes(), name
        elif name != "receivers.json":
            assert (packed / name).read_bytes() == (plain / name).read_bytes(), name
    # the reader skips our type 2 records by how our writer begins them (run/message_log.py)
    from sumo_attacks.run.message_log import OWN_STATE_PREFIX

    own = [line for name in names if name.startswith("traceJSON-") for line in (plain / name).read_bytes().splitlines()
           if json.loads(line)["type"] == 2]
    assert own and all(line.startswith(OWN_STATE_PREFIX) for line in own)
    meta = json.loads((packed / "receivers.json").read_text())
    assert meta["format"] == "veremi-gz" and all((packed / r["file"]).is_file() for r in meta["receivers"].values())
    assert score_logs([packed_out]) == score_logs([out])


def test_attach_names_the_message_formats_it_takes(tmp_path):
    import sumo_attacks
    from sumo_attacks.core.errors import ConfigError

    with pytest.raises(ConfigError) as err:  # checked before SUMO is asked anything
        sumo_attacks.attach(None, attack="ba", targets="fraction:0.3", windows=[(40, 60)], out=tmp_path, messages="json")
    assert "'veremi' or 'veremi-gz'" in str(err.value) and "messages" in str(err.value)
