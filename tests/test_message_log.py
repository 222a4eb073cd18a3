"""`sumo-attacks detect` on a small hand-written log in the VeReMi Extension layout (no SUMO)."""

import csv
import json
from pathlib import Path

import pytest

from sumo_attacks.cli import main
from sumo_attacks.core.attacker_types import attacker_type
from sumo_attacks.detectors import build_detector
from sumo_attacks.run.message_log import read_log, score_logs


def _write(folder: Path, fake_from: float = 2.0, fake_gap_m: float = 40.0, with_ext: bool = True) -> None:
    """Receiver 7 follows sender 8 on a straight road (y = 0, heading east) at 10 m/s, 20 m gap.
    From `fake_from` s the beacons put the sender `fake_gap_m` ahead (a ConstPosOffset, code 2)."""
    folder.mkdir(parents=True, exist_ok=True)
    trace, truth = [], []
    mid = 0
    for k in range(40):  # 10 Hz for 4 s
        t = round(k * 0.1, 3)
        own_x = 10.0 * t
        sender_x = own_x + 20.0 + 5.0  # gap 20 m, vehicle length 5 m
        trace.append({"type": 2, "rcvTime": t, "pos": [own_x, 0.0, 0.0], "pos_noise": [0, 0, 0], "spd": [10.0, 0.0, 0.0],
                      "spd_noise": [0, 0, 0], "acl": [0, 0, 0], "acl_noise": [0, 0, 0], "hed": [1, 0, 0], "hed_noise": [0, 0, 0]})
        mid += 1
        fake = t >= fake_from
        claimed_x = own_x + fake_gap_m + 5.0 if fake else sender_x
        rec = {"type": 3, "rcvTime": t, "sendTime": t, "sender": 8, "senderPseudo": 18, "messageID": mid,
               "pos": [claimed_x, 0.0, 0.0], "pos_noise": [0, 0, 0], "spd": [10.0, 0.0, 0.0], "spd_noise": [0, 0, 0],
               "acl": [0, 0, 0], "acl_noise": [0, 0, 0], "hed": [1, 0, 0], "hed_noise": [0, 0, 0]}
        gt = {"type": 4, "sendTime": t, "sender": 8, "senderPseudo": 18, "messageID": mid, "pos": [sender_x, 0.0, 0.0],
              "pos_noise": [0, 0, 0], "spd": [10.0, 0.0, 0.0], "spd_noise": [0, 0, 0], "acl": [0, 0, 0],
              "acl_noise": [0, 0, 0], "hed": [1, 0, 0], "hed_noise": [0, 0, 0], "attackerType": 2 if fake else 0}
        if with_ext:
            rec["gap"] = (fake_gap_m if fake else 20.0)
            gt["gap"] = 20.0
        trace.append(rec)
        truth.append(gt)
    (folder / "traceJSON-7-13-A0-0-0.json").write_text("".join(json.dumps(r) + "\n" for r in trace))
    (folder / "traceGroundTruthJSON-0.json").write_text("".join(json.dumps(r) + "\n" for r in truth))


def test_reader_ranges_positions_without_our_fields(tmp_path):
    _write(tmp_path / "log", with_ext=False)
    messages = read_log(tmp_path / "log")
    assert len(messages) == 40
    first, last = messages[0], messages[-1]
    assert first.observation.truth.gap_m == pytest.approx(20.0) and first.observation.received.gap_m == pytest.approx(20.0)
    assert last.code == 2 and last.observation.received.gap_m == pytest.approx(40.0)
    assert last.stream == "7<-8"


def test_scores_of_a_position_offset(tmp_path):
    _write(tmp_path / "log")
    rows = score_logs([tmp_path / "log"], [build_detector("consistency")])
    (row,) = rows
    assert row["attacker_type"] == 2 and row["attack"] == "ConstPosOffset"
    assert row["positives"] == 20 and row["negatives"] == 20
    # consistency: 3 inconsistent samples in a row raise the alarm, so the first two fakes are missed
    assert row["fp"] == 0 and row["tp"] == 18 and row["fn"] == 2
    assert row["precision"] == 1.0 and row["recall"] == pytest.approx(0.9)
    assert row["tpr"] == 1.0 and row["first_latency_s"] == pytest.approx(0.2)


def test_a_fake_within_the_noise_is_not_detectable(tmp_path):
    _write(tmp_path / "log", fake_gap_m=20.1)  # 0.1 m: inside the 0.5 m sensor noise
    (row,) = score_logs([tmp_path / "log"], [build_detector("consistency")])
    assert row["detectable"] == 0 and row["tp"] == 0


def test_detect_cli_writes_scores(tmp_path):
    _write(tmp_path / "log")
    assert main(["detect", str(tmp_path / "log"), "--out", str(tmp_path / "out")]) == 0
    rows = list(csv.DictReader(open(tmp_path / "out" / "scores.csv")))
    assert {r["detector"] for r in rows} >= {"consistency", "plausibility", "residual"}


def test_detect_cli_bad_input(tmp_path, capsys):
    _write(tmp_path / "log")
    path = tmp_path / "log" / "traceJSON-7-13-A0-0-0.json"
    path.write_text(path.read_text() + "{not json\n")
    assert main(["detect", str(tmp_path / "log"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "traceJSON-7-13-A0-0-0.json" in err and "line 81" in err and err.count("\n") == 1
    (tmp_path / "log" / "traceGroundTruthJSON-0.json").write_text("")
    path.write_text(path.read_text().replace("{not json\n", ""))
    assert main(["detect", str(tmp_path / "log"), "--out", str(tmp_path / "out")]) == 2
    assert "has no type 4 record" in capsys.readouterr().err


@pytest.mark.parametrize("attack, params, code", [
    ("none", {}, 0), ("dpda", {}, 20), ("pa", {}, 21), ("fa", {}, 22), ("ba", {}, 23), ("ava", {}, 24), ("ma", {}, 25),
    ("constant", {"falsify": "speed"}, 5), ("constant", {}, 1), ("offset", {"gap_offset_m": 0.0}, 6), ("offset", {}, 2),
    ("random", {"mode": "offset", "falsify": "speed"}, 8), ("eventual_stop", {}, 9), ("replay", {}, 11), ("dos", {}, 13),
])
def test_attacker_types(attack, params, code):
    assert attacker_type(attack, params) == code


def test_every_registered_attack_has_a_code():
    from sumo_attacks.attacks import registered

    for name in registered():
        assert isinstance(attacker_type(name), int)


def _gzip_files(folder: Path) -> None:
    """Every JSON-lines file of a log gzip-compressed in place (`name.json` -> `name.json.gz`)."""
    import gzip

    for path in sorted(folder.glob("*.json")):
        (folder / (path.name + ".gz")).write_bytes(gzip.compress(path.read_bytes()))
        path.unlink()


def test_a_gzipped_log_reads_as_the_plain_one(tmp_path):
    _write(tmp_path / "plain")
    _write(tmp_path / "packed")
    _gzip_files(tmp_path / "packed")
    assert sorted(p.name for p in (tmp_path / "packed").iterdir()) == ["traceGroundTruthJSON-0.json.gz",
                                                                        "traceJSON-7-13-A0-0-0.json.gz"]
    plain, packed = read_log(tmp_path / "plain"), read_log(tmp_path / "packed")
    assert len(packed) == 40 and packed == plain
    detector = [build_detector("consistency")]
    assert score_logs([tmp_path / "packed"], detector) == score_logs([tmp_path / "plain"], detector)


def test_a_log_both_plain_and_gzipped_or_a_broken_gzip_is_one_line_and_exit_2(tmp_path, capsys):
    import gzip

    folder = tmp_path / "log"
    _write(folder)
    trace = folder / "traceJSON-7-13-A0-0-0.json"
    (folder / (trace.name + ".gz")).write_bytes(gzip.compress(trace.read_bytes()))
    assert main(["detect", str(folder), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "traceJSON-7-13-A0-0-0.json" in err and "keep one" in err and err.count("\n") == 1
    trace.unlink()
    packed = folder / (trace.name + ".gz")
    packed.write_bytes(packed.read_bytes()[:-40])  # cut short: no end of stream
    assert main(["detect", str(folder), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "traceJSON-7-13-A0-0-0.json.gz" in err and "not readable" in err and err.count("\n") == 1
    assert not (tmp_path / "out" / "scores.csv").exists()


def test_our_log_without_gaps_is_ranged_from_its_own_state_records(tmp_path):
    """Our logs (receivers.json beside them) are read without their type 2 records, which only a
    beacon without gap and own speed needs; one that lacks them has its file read whole."""
    _write(tmp_path / "foreign", with_ext=False)
    _write(tmp_path / "ours", with_ext=False)
    (tmp_path / "ours" / "receivers.json").write_text(json.dumps({"format": "veremi", "receivers": {
        "7": {"file": "traceJSON-7-13-A0-0-0.json", "idm": None}}}))
    ours = read_log(tmp_path / "ours")
    assert len(ours) == 40 and ours[-1].observation.received.gap_m == pytest.approx(40.0)
    assert [m.observation for m in ours] == [m.observation for m in read_log(tmp_path / "foreign")]
    assert {m.stream for m in ours} == {"7"}  # ours: one stream per receiver


def test_json_values_beyond_strict_json_are_read_as_json_reads_them(tmp_path):
    """Our writer may write NaN and Infinity (json.dumps allow_nan); the fast parser refuses them."""
    _write(tmp_path / "log")
    path = tmp_path / "log" / "traceJSON-7-13-A0-0-0.json"
    lines = path.read_text().splitlines()
    record = json.loads(lines[1])
    record["acl"] = [float("nan"), float("inf"), 0.0]
    lines[1] = json.dumps(record)
    assert "NaN" in lines[1] and "Infinity" in lines[1]
    path.write_text("\n".join(lines) + "\n")
    messages = read_log(tmp_path / "log")
    assert len(messages) == 40 and messages[0].observation.received.gap_m == pytest.approx(20.0)


def test_a_decompression_bomb_or_an_endless_line_is_refused_with_one_line_and_exit_2(tmp_path, capsys):
    import gzip

    import sumo_attacks.run.message_log as message_log

    folder = tmp_path / "log"
    _write(folder)
    trace = folder / "traceJSON-7-13-A0-0-0.json"
    packed = folder / (trace.name + ".gz")
    with gzip.open(packed, "wb") as gz:  # about 80 kB that decompress to 80 MB of blank lines of 512 kB
        for _ in range(160):
            gz.write(b" " * (1 << 19) + b"\n")
    trace.unlink()
    assert packed.stat().st_size < 200_000
    assert main(["detect", str(folder), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "traceJSON-7-13-A0-0-0.json.gz" in err and "decompression bomb" in err and err.count("\n") == 1
    packed.unlink()
    _write(folder)  # the plain log again, with one line of 1 MiB and a byte
    trace.write_text(trace.read_text() + "[" + " " * message_log.MAX_LINE_BYTES + "]\n")
    assert main(["detect", str(folder), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "line 81" in err and "longer than 1 MiB" in err and err.count("\n") == 1
    assert not (tmp_path / "out" / "scores.csv").exists()


@pytest.mark.parametrize(("file", "key", "value", "words"), [
    ("trace", "rcvTime", "abc", "rcvTime: expected a finite number of seconds, got 'abc'"),
    ("trace", "rcvTime", float("nan"), "rcvTime: expected a finite number of seconds, got nan"),
    ("trace", "type", "3", "type: expected a whole number (2, 3 or 4), got '3'"),
    ("trace", "gap", "far", "gap: expected a number, got 'far'"),
    ("trace", "messageID", 1.5, "messageID: expected a whole number, got 1.5"),
    ("trace", "messageID", float("inf"), "messageID: expected a whole number, got inf"),
    ("truth", "attackerType", "evil", "attackerType: expected a whole number >= 0, got 'evil'"),
    ("truth", "attackerType", -5, "attackerType: expected a whole number >= 0, got -5"),
    ("truth", "forced", "no", "forced: expected true or false, got 'no'"),  # before: read as true
])
def test_a_field_of_the_wrong_type_is_one_line_naming_the_file_and_field(tmp_path, capsys, file, key, value, words):
    """Before: a traceback (float('abc') in the time order, int(inf), int('evil')) or, for forced, a silent true."""
    _write(tmp_path / "log")
    name = "traceJSON-7-13-A0-0-0.json" if file == "trace" else "traceGroundTruthJSON-0.json"
    path = tmp_path / "log" / name
    lines = path.read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if json.loads(line)["type"] in (3, 4))
    record = json.loads(lines[at])
    record[key] = value
    lines[at] = json.dumps(record)
    path.write_text("\n".join(lines) + "\n")
    assert main(["detect", str(tmp_path / "log"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and name in err and words in err, err
    assert not (tmp_path / "out" / "scores.csv").exists()


IDM = {"accel_mps2": 2.0, "decel_mps2": 3.0, "delta": 4.0, "desired_speed_mps": 30.0, "min_gap_m": 2.0, "tau_s": 1.5}
CONSEQUENCES = "messageID,severity,collision_s\n1,negligible,\n2,collision,3.5\n"


@pytest.mark.parametrize(("file", "text", "words"), [
    ("receivers.json", "{bad", "receivers.json: not valid JSON"),
    ("receivers.json", "[1, 2]", "receivers.json: receivers: expected an object"),
    ("receivers.json", json.dumps({"receivers": {"7": {"idm": IDM}}}), "receivers.7.file: expected the name of its trace file"),
    ("receivers.json", json.dumps({"receivers": {"7": {"file": "traceJSON-7-13-A0-0-0.json", "idm": {**IDM, "tau_s": "x"}}}}),
     "receivers.7.idm.tau_s: expected a finite number >= 0, got 'x'"),
    ("receivers.json", json.dumps({"receivers": {"7": {"file": "traceJSON-7-13-A0-0-0.json", "idm": {**IDM, "foo": 1}}}}),
     "receivers.7.idm: expected exactly accel_mps2"),
    ("consequences.csv", CONSEQUENCES.replace("\n1,", "\nx,"), "consequences.csv: line 2: messageID: expected a whole number"),
    ("consequences.csv", CONSEQUENCES.replace("negligible", "deadly"), "line 2: severity: expected one of non-effective"),
    ("consequences.csv", CONSEQUENCES.replace("3.5", "soon"), "line 3: collision_s: expected a time in s or nothing"),
    ("consequences.csv", CONSEQUENCES.replace("messageID", "mid"), "consequences.csv: messageID: missing column"),
    ("trace", '{"type": 2, "rcvTime": 0.0, "pos": [0', "traceJSON-7-13-A0-0-0.json: line 1: not a JSON object (cut short)"),
])
def test_a_broken_file_beside_our_traces_is_one_line_naming_it(tmp_path, capsys, file, text, words):
    """Before: tracebacks (json.loads, KeyError 'file', IdmParams(**...), int('x'), a severity not
    in the classes), and a type 2 line cut short in our logs passed unread."""
    log = tmp_path / "log"
    _write(log)
    (log / "receivers.json").write_text(json.dumps({"format": "veremi", "receivers": {
        "7": {"file": "traceJSON-7-13-A0-0-0.json", "idm": IDM}}}))
    (log / "consequences.csv").write_text(CONSEQUENCES)
    assert main(["detect", str(log), "--out", str(tmp_path / "good")]) == 0  # the files as our writer writes them
    if file == "trace":
        path = log / "traceJSON-7-13-A0-0-0.json"
        lines = path.read_text().splitlines()
        path.write_text("\n".join([text, *lines[1:]]) + "\n")
    else:
        (log / file).write_text(text)
    capsys.readouterr()
    assert main(["detect", str(log), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    assert not (tmp_path / "out" / "scores.csv").exists()


def test_the_consequences_weigh_the_messages_and_give_their_collision_times(tmp_path):
    from sumo_attacks.run.message_files import read_consequences

    (tmp_path / "c.csv").write_text(CONSEQUENCES)
    assert read_consequences(tmp_path / "c.csv") == ({1: 2.0, 2: 5.0}, {2: 3.5})
    assert read_consequences(tmp_path / "missing.csv") == ({}, {})


def test_receivers_whose_ids_replace_alike_keep_trace_files_of_their_own():
    """Before, `a-1`, `a_1` and `a:1` all wrote traceJSON-a_1-a_1-...: one file, the last receiver's."""
    from sumo_attacks.run.messages import trace_file_name

    names = {trace_file_name(vid, 2) for vid in ("a-1", "a_1", "a:1", "a 1", "A-1")}
    assert len(names) == 5
    assert trace_file_name("f.12", 0) == "traceJSON-f.12-f.12-A0-0-0.json"  # ids a file name can hold: as they are
    assert trace_file_name("a:1", 2) == trace_file_name("a:1", 2)  # the same id, the same file, run after run
    assert "/" not in trace_file_name("../x", 2) and not trace_file_name("..", 2).startswith("traceJSON-..-")


def _cut_trace(log: Path) -> None:
    path = log / "traceJSON-7-13-A0-0-0.json"
    path.write_text("".join(line + "\n" for line in path.read_text().splitlines()[:-10]))  # whole lines, the last 10 gone


def _foreign_truth(log: Path) -> None:
    path = log / "traceGroundTruthJSON-0.json"
    records = [json.loads(line) for line in path.read_text().splitlines()]
    records[4]["sender"], records[4]["sendTime"] = "99", 60.0  # message 5 of another run
    path.write_text("".join(json.dumps(r) + "\n" for r in records))


def _foreign_consequences(log: Path) -> None:
    (log / "consequences.csv").write_text("messageID,receiver,attackerType,severity,collision_s\n1,acc.22,23,negligible,\n")


@pytest.mark.parametrize(("change", "words"), [
    (_cut_trace, "5 type 4 record(s) without their type 3 record in any trace file, e.g. 36"),
    (lambda log: (log / "traceJSON-7-13-A0-0-0.json").write_text(""), "40 type 4 record(s) without their type 3 record"),
    (_foreign_truth, "traceJSON-7-13-A0-0-0.json: messageID: 5 is sender 8 at 0.4 s to '7' here, but sender '99' at 60.0 s"),
    (_foreign_consequences, "consequences.csv: line 2: messageID: 1 is {'receiver': 'acc.22', 'attackerType': '23'} here"),
])
def test_our_log_with_a_trace_cut_short_or_files_of_another_run_is_one_line(tmp_path, capsys, change, words):
    """Our logs hold one type 4 record per type 3 record, of the same message. Before, a trace file emptied or
    cut at a line boundary lost its receiver's messages from the scores, and a ground truth or consequences.csv
    of another run was matched by messageID alone (exit 0 with every message relabelled)."""
    log = tmp_path / "log"
    _write(log)
    (log / "receivers.json").write_text(json.dumps({"format": "veremi", "receivers": {
        "7": {"file": "traceJSON-7-13-A0-0-0.json", "idm": IDM}}}))
    (log / "consequences.csv").write_text("messageID,receiver,attackerType,severity,collision_s\n1,7,0,negligible,\n")
    assert main(["detect", str(log), "--out", str(tmp_path / "good")]) == 0
    change(log)
    capsys.readouterr()
    assert main(["detect", str(log), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err


def test_our_log_with_a_lost_beacon_has_no_type_3_record_for_it(tmp_path):
    """A beacon the attack made not arrive (DPDA, DoS) has its type 4 record, `"lost": true`, and no type 3
    record: not a trace cut short (the detection study's DPDA logs hold such records)."""
    log = tmp_path / "log"
    _write(log)
    (log / "receivers.json").write_text(json.dumps({"format": "veremi", "receivers": {
        "7": {"file": "traceJSON-7-13-A0-0-0.json", "idm": IDM}}}))
    trace = log / "traceJSON-7-13-A0-0-0.json"
    trace.write_text("".join(line + "\n" for line in trace.read_text().splitlines() if '"messageID": 40,' not in line))
    truth = log / "traceGroundTruthJSON-0.json"
    records = [json.loads(line) for line in truth.read_text().splitlines()]
    records[-1]["lost"] = True
    truth.write_text("".join(json.dumps(r) + "\n" for r in records))
    assert main(["detect", str(log), "--out", str(tmp_path / "out")]) == 0
    records[-1].pop("lost")
    truth.write_text("".join(json.dumps(r) + "\n" for r in records))
    assert main(["detect", str(log), "--out", str(tmp_path / "out2")]) == 2
