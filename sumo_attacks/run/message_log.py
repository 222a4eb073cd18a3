"""Reading V2X message logs in the VeReMi Extension layout and scoring the registered detectors on them.

`read_log(folder)` turns a log (ours from `--messages veremi`, or a VeReMi Extension download)
into per-stream lists of `LogMessage`: each type 3 record, with the ground truth of its
messageID, as the `Observation` a detector sees in a run (sumo_attacks/detectors/base.py).
`score_logs(folders)` feeds every registered detector with them and gives, per attacker type
and detector, the rows of `scores.csv` (docs/messages.md, column by column). Pure: no SUMO.

Streams: in our logs one per receiver (the in-run detectors watch one vehicle each; so the two
paths see the same stream); in a foreign log, where a receiver hears many senders, one per
(receiver, sender). Our logs carry the gaps and the speed the ACC used (`gap`, `ownSpd`);
without them the gap is the distance between the two positions minus `DEFAULT_LENGTH_M`.
"""

from __future__ import annotations

import gc
import gzip
import io
import json
import math
import re
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import orjson

from sumo_attacks.core import scoring
from sumo_attacks.core.attacker_types import GENUINE, code_name
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.idm import IdmParams
from sumo_attacks.core.perception import Perceived, Perception, VehicleState
from sumo_attacks.detectors import Detector, Observation, build_detector
from sumo_attacks.detectors.base import registered
from sumo_attacks.detectors.sensor import OnboardSensor
from sumo_attacks.run.message_files import read_consequences, read_receivers

DEFAULT_LENGTH_M = 5.0  # [m] vehicle length assumed when a log has no gaps (VeReMi: positions only)
#: IDM parameters of a receiver whose log does not give them (the paper's ICE-ACC vType)
DEFAULT_IDM = IdmParams(2.0, 3.0, 4.0, 2.0, 1.5, 30.0)
SCORES_FILE = "scores.csv"
SCORE_COLUMNS = (
    "attacker_type", "attack", "detector", "positives", "negatives", "tp", "fp", "fn", "precision", "recall", "f1",
    "weighted_recall", "weighted_f1", "attacked_streams", "detectable", "detected", "tpr", "first_latency_s",
    "median_latency_s", "negative_streams", "false_positive_streams", "fpr",
)


@dataclass(frozen=True)
class LogMessage:
    stream: str
    message_id: int
    code: int  # attackerType of its ground truth
    observation: Observation
    forced: bool = False
    weight: float = 1.0  # 1 + the rank of its consequence's severity class (1 without consequences)
    collision_s: float = math.nan


def log_folder(path: Path) -> Path:
    """The folder holding the trace files: `path` itself or its `messages/` (a run folder)."""
    path = Path(path)
    if (path / "messages").is_dir():
        return path / "messages"
    if not path.is_dir():
        raise ConfigError(str(path), "LOGS", "not a folder")
    return path


#: how our writer (run/messages.py, json.dumps) begins a type 2 record: what read_log skips in our logs
OWN_STATE_PREFIX = b'{"type": 2,'


#: [bytes] the longest line a log may have (our records are under 1 kB; VeReMi's too)
MAX_LINE_BYTES = 1 << 20
#: a .gz log may decompress to this many times its size (ours: about 5), or to GZIP_FLOOR_BYTES, whichever is more
MAX_GZIP_RATIO = 100
GZIP_FLOOR_BYTES = 64 << 20


def _jsonl(path: Path, skip: bytes | None = None) -> Iterable[dict]:
    """The JSON objects of a JSON-lines file, plain or gzip-compressed (`.gz`); lines that begin
    with `skip` are passed over unparsed. Parsed by orjson (3.1x the standard library's speed
    on these records); a line it refuses is parsed again by `json`, which also takes the NaN and
    Infinity our writer may write (`allow_nan`), so the records are json.loads's either way.
    A line longer than MAX_LINE_BYTES, or a .gz that decompresses beyond MAX_GZIP_RATIO times its
    size (a decompression bomb), is refused before it fills the memory."""
    n = 0
    packed = path.name.endswith(".gz")
    try:
        budget = max(GZIP_FLOOR_BYTES, MAX_GZIP_RATIO * path.stat().st_size) if packed else math.inf
        with (io.BufferedReader(gzip.open(path, "rb"), 1 << 20) if packed else open(path, "rb")) as f:
            while line := f.readline(MAX_LINE_BYTES + 1):
                n += 1
                budget -= len(line)
                if len(line) > MAX_LINE_BYTES:
                    raise ConfigError(str(path), f"line {n}", f"longer than {MAX_LINE_BYTES >> 20} MiB: not a message log")
                if budget < 0:
                    raise ConfigError(str(path), "", f"decompresses to more than {MAX_GZIP_RATIO}x its size: refused "
                                                     f"(a decompression bomb?)")
                if skip is not None and line.startswith(skip):
                    if not line.rstrip().endswith(b"}"):  # passed over unparsed, but not a line cut short
                        raise ConfigError(str(path), f"line {n}", "not a JSON object (cut short)")
                    continue
                if not line.strip():
                    continue
                try:
                    record = orjson.loads(line)
                except ValueError:
                    try:
                        record = json.loads(line)
                    except json.JSONDecodeError as exc:
                        raise ConfigError(str(path), f"line {n}", f"not a JSON object ({exc.msg})") from None
                    except RecursionError:  # before: a traceback
                        raise ConfigError(str(path), f"line {n}", "not a JSON object (nested too deep)") from None
                if not isinstance(record, dict):
                    raise ConfigError(str(path), f"line {n}", "not a JSON object")
                yield record
    except (OSError, EOFError, UnicodeDecodeError) as exc:  # gzip.BadGzipFile is an OSError
        raise ConfigError(str(path), f"line {n + 1}", f"not readable ({exc})") from None


def _files(folder: Path, pattern: str) -> list[Path]:
    """The files of `pattern` (`*.json`) in folder, plain or as `.json.gz`; one of each name."""
    plain, packed = sorted(folder.glob(pattern)), sorted(folder.glob(pattern + ".gz"))
    both = {p.name for p in plain} & {p.name[:-3] for p in packed}
    if both:
        name = sorted(both)[0]
        raise ConfigError(str(folder / name), "LOGS", f"both {name} and {name}.gz are here: keep one")
    return sorted(plain + packed)


_NUMBER_TYPES = frozenset((int, float, bool))  # what isinstance(x, (int, float)) accepts of JSON's values
_FLOAT_TYPES = frozenset((int, float))


def _vec(record: dict, key: str, path: Path) -> list[float]:
    value = record.get(key)
    if type(value) is not list or len(value) < 2 or [x for x in value if type(x) not in _NUMBER_TYPES]:
        raise ConfigError(str(path), key, f"expected a list of numbers [x, y, z], got {value!r} (messageID {record.get('messageID')})")
    return [float(x) for x in value]


def _norm(v: Sequence[float]) -> float:
    return math.hypot(v[0], v[1])


def _number(record: dict, key: str, path: Path) -> float:
    value = record.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(str(path), key, f"expected a number, got {value!r} (messageID {record.get('messageID')})")
    return float(value)


def _message_id(record: dict, path: Path) -> int:
    value = _number(record, "messageID", path)
    if not math.isfinite(value) or value != int(value):
        raise ConfigError(str(path), "messageID", f"expected a whole number, got {record.get('messageID')!r}")
    return int(value)


def _attacker_type(record: dict, path: Path) -> int:
    value = record.get("attackerType", GENUINE)
    if type(value) is not int or value < 0:
        raise ConfigError(str(path), "attackerType", f"expected a whole number >= 0, got {value!r} "
                                                     f"(messageID {record.get('messageID')})")
    return value


def _forced(record: dict, path: Path) -> bool:
    value = record.get("forced", False)
    if type(value) is not bool:
        raise ConfigError(str(path), "forced", f"expected true or false, got {value!r} (messageID {record.get('messageID')})")
    return value


def _order_key(path: Path):
    """A record's place in time order, (rcvTime, type), both checked: a finite time, a whole-number type."""
    def key(record: dict) -> tuple[float, int]:
        t, kind = record.get("rcvTime", 0.0), record.get("type", 0)
        if type(t) not in _FLOAT_TYPES or not math.isfinite(t):
            raise ConfigError(str(path), "rcvTime", f"expected a finite number of seconds, got {t!r} "
                                                    f"(messageID {record.get('messageID')})")
        if type(kind) is not int:
            raise ConfigError(str(path), "type", f"expected a whole number (2, 3 or 4), got {kind!r} "
                                                 f"(messageID {record.get('messageID')})")
        return float(t), kind
    return key


@contextmanager
def gc_paused():
    """Python's cyclic garbage collector paused, then restored as it was. Reading and scoring a log
    make hundreds of thousands of small objects, none in a cycle, and the collector's passes over
    the growing heap took 29 % of score_logs's time (1.18 s of 4.02 s CPU on the study's 8 ring PA
    logs, measured with gc.callbacks)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def read_log(path: Path, prefix: str = "") -> list[LogMessage]:
    """Every type 3 record of one log as a LogMessage, stream by stream, in time order."""
    with gc_paused():
        return _read_log(path, prefix)


def _read_log(path: Path, prefix: str) -> list[LogMessage]:
    folder = log_folder(path)
    traces = _files(folder, "traceJSON-*.json")
    truths = _files(folder, "traceGroundTruthJSON*.json")
    if not traces or not truths:
        raise ConfigError(str(folder), "LOGS", "expected traceJSON-*.json and traceGroundTruthJSON-*.json files, plain or .gz "
                                               "(VeReMi Extension layout)")
    ours = (folder / "receivers.json").is_file()
    receivers, idm = read_receivers(folder / "receivers.json") if ours else ({}, {})
    truth: dict[int, dict] = {}
    truth_file: dict[int, Path] = {}
    seen: set[int] = set()  # the messageIDs of the type 3 records read
    for tpath in truths:
        for r in _jsonl(tpath):
            if r.get("type") == 4:  # its fields checked here, where the file is known
                _attacker_type(r, tpath), _forced(r, tpath)
                for key in ("gap", "ownSpd"):
                    if key in r:
                        _number(r, key, tpath)
                mid = _message_id(r, tpath)
                truth[mid] = r
                truth_file[mid] = tpath
    weights, crashes = read_consequences(folder / "consequences.csv", truth if ours else None)
    out: list[LogMessage] = []
    for tpath in traces:
        receiver = receivers.get(tpath.name) or _receiver_of(tpath.name)
        own_pos, own_speed = None, None
        records = _trace_records(tpath, ours, truth)
        for r in records:
            kind = r.get("type")
            if kind == 2:
                own_pos, own_speed = _vec(r, "pos", tpath), _norm(_vec(r, "spd", tpath))
                continue
            if kind != 3:
                continue
            mid = _message_id(r, tpath)
            gt = truth.get(mid)
            if gt is None:
                raise ConfigError(str(tpath), "messageID", f"{mid} has no type 4 record in the ground truth")
            if ours:
                _same_message(r, gt, receiver, mid, tpath, truth_file[mid])
                seen.add(mid)
            t = _number(r, "rcvTime", tpath)
            sender = str(r.get("sender", ""))
            pos, gt_pos = _vec(r, "pos", tpath), _vec(gt, "pos", tpath)
            if own_pos is None and ("gap" not in gt or "gap" not in r):
                continue  # no own position yet to range from
            own_true = float(gt["ownSpd"]) if "ownSpd" in gt else own_speed
            gap_true = float(gt["gap"]) if "gap" in gt else math.dist(gt_pos[:2], own_pos[:2]) - DEFAULT_LENGTH_M
            gap_rx = _number(r, "gap", tpath) if "gap" in r else math.dist(pos[:2], own_pos[:2]) - DEFAULT_LENGTH_M
            own_rx = _number(r, "ownSpd", tpath) if "ownSpd" in r else own_true
            leader_true, leader_rx = _norm(_vec(gt, "spd", tpath)), _norm(_vec(r, "spd", tpath))
            stream = prefix + (receiver if ours else f"{receiver}<-{sender}")
            chain = (VehicleState(receiver, own_true, gap_true, DEFAULT_LENGTH_M),
                     VehicleState(sender, leader_true, math.inf, DEFAULT_LENGTH_M))
            obs = Observation(t, receiver, Perception(t, chain), Perceived(own_rx, gap_rx, leader_rx - own_rx),
                              idm.get(receiver, DEFAULT_IDM))
            out.append(LogMessage(stream, mid, gt.get("attackerType", GENUINE), obs, gt.get("forced", False),
                                  weights.get(mid, 1.0), crashes.get(mid, math.nan)))
    # ours: a type 3 record for each type 4 record, but of a beacon the attack made not arrive (lost)
    unseen = sorted(mid for mid, r in truth.items() if mid not in seen and not r.get("lost")) if ours else ()
    if unseen:
        missing = unseen[0]
        raise ConfigError(str(truth_file[missing]), "messageID",
                          f"{len(unseen)} type 4 record(s) without their type 3 record in any trace file, e.g. "
                          f"{missing} (receiver {truth[missing].get('receiver', '?')}): a trace file is missing, emptied or "
                          "cut short")
    return out


def _same_message(record: dict, gt: dict, receiver: str, mid: int, path: Path, truth_path: Path) -> None:
    """Ours: a type 3 record and its type 4 record are of one message (receiver, sender, send time), else the
    log's files come from different runs."""
    def told(r: dict, who: str) -> str:
        return f"sender {r.get('sender')!r} at {r.get('sendTime')!r} s" + (f" to {who!r}" if who else "")

    same = gt.get("receiver", receiver) == receiver and gt.get("sender", record.get("sender")) == record.get("sender")
    send, gt_send = record.get("sendTime"), gt.get("sendTime")
    if same and isinstance(send, (int, float)) and isinstance(gt_send, (int, float)):
        same = abs(send - gt_send) <= 1e-6
    if not same:
        raise ConfigError(str(path), "messageID", f"{mid} is {told(record, receiver)} here, but {told(gt, gt.get('receiver', ''))} "
                                                  f"in {truth_path.name}: the log's files come from different runs")


def _trace_records(path: Path, ours: bool, truth: dict[int, dict]) -> list[dict]:
    """A trace file's records in time order. Ours (receivers.json beside them) carry the gap and own
    speed in every type 3 record and its ground truth, so their type 2 records (the receiver's own
    state, read only to range a beacon without them) are not parsed; where one lacks them after
    all, the file is read whole."""
    def in_order(records):
        return sorted(records, key=_order_key(path))

    if not ours:
        return in_order(_jsonl(path))
    records = list(_jsonl(path, skip=OWN_STATE_PREFIX))
    for r in records:
        mid = r.get("messageID")
        gt = truth.get(int(mid)) if isinstance(mid, (int, float)) and math.isfinite(mid) else None
        if r.get("type") == 3 and not ("gap" in r and "ownSpd" in r and _has_ranges(gt)):
            return in_order(_jsonl(path))
    return in_order(records)


def _has_ranges(gt: dict | None) -> bool:
    return gt is None or ("gap" in gt and "ownSpd" in gt)  # None: the caller names the missing ground truth


def _receiver_of(name: str) -> str:
    m = re.match(r"traceJSON-([^-]+)-", name)
    return m.group(1) if m else name


# ------------------------------------------------------------------------------ scoring

def _ratio(a: float, b: float) -> float:
    return a / b if b else math.nan


def _f1(p: float, r: float) -> float:
    return 2 * p * r / (p + r) if p + r > 0 and not (math.isnan(p) or math.isnan(r)) else math.nan


def score_messages(messages: Sequence[LogMessage], detectors: Sequence[Detector] | None = None) -> list[dict]:
    """The scores.csv rows: per attacker type present (0 alone when the log has no attack) and detector."""
    if detectors is None:
        detectors = [build_detector(name) for name in registered()]
    streams: dict[str, list[LogMessage]] = {}
    for m in messages:
        streams.setdefault(m.stream, []).append(m)
    for s in streams.values():
        s.sort(key=lambda m: m.observation.time_s)
    codes = sorted({m.code for m in messages} - {GENUINE}) or [GENUINE]
    crash = min((m.collision_s for m in messages if not math.isnan(m.collision_s)), default=None)
    sensor = OnboardSensor()
    sigmas = (sensor.gap_noise_m, sensor.speed_noise_mps, sensor.own_speed_noise_mps)
    rows = []
    for det in detectors:
        flagged: dict[int, bool] = {}
        episodes: dict[str, list[scoring.Episode]] = {}
        for name, stream in streams.items():
            monitor = det.monitor(name)
            on_since, eps = None, []
            for m in stream:
                on = monitor.update(m.observation)
                flagged[m.stream, m.message_id] = on
                t = m.observation.time_s
                if on and on_since is None:
                    on_since = (t, monitor.reason)
                elif not on and on_since is not None:
                    eps.append(scoring.Episode(on_since[0], t, on_since[1]))
                    on_since = None
            if on_since is not None:
                eps.append(scoring.Episode(on_since[0], None, on_since[1]))
            episodes[name] = eps
        negatives = [m for m in messages if m.code == GENUINE]
        fp = sum(flagged[m.stream, m.message_id] for m in negatives)
        for code in codes:
            pos = [m for m in messages if m.code == code] if code != GENUINE else []
            tp = sum(flagged[m.stream, m.message_id] for m in pos)
            precision, recall = _ratio(tp, tp + fp), _ratio(tp, len(pos))
            wsum = sum(m.weight for m in pos)
            wrecall = _ratio(sum(m.weight for m in pos if flagged[m.stream, m.message_id]), wsum)
            vehicles = []
            for name, stream in streams.items():
                ours = [m for m in stream if m.code == code] if code != GENUINE else []
                attacked_any = any(m.code != GENUINE for m in stream)
                run_end = stream[-1].observation.time_s
                if ours:
                    onset = ours[0].observation.time_s
                    after = [m.observation.time_s for m in stream if m.observation.time_s > ours[-1].observation.time_s and m.code == GENUINE]
                    dev = scoring.Deviation(forced=any(m.forced for m in ours))
                    for m in ours:
                        o = m.observation
                        d = scoring.input_deviation(o.truth.gap_m, o.truth.leader_speed_mps, o.truth.speed_mps, o.received.gap_m,
                                                    o.received_leader_speed_mps, o.received.speed_mps)
                        dev = scoring.Deviation(max(dev.gap_m, d[0]), max(dev.leader_speed_mps, d[1]), max(dev.own_speed_mps, d[2]), dev.forced)
                    vehicles.append(scoring.score_vehicle(name, episodes[name], attacked=True, detectable=dev.detectable(*sigmas),
                                                          onset_s=onset, end_s=after[0] if after else None, run_end_s=run_end,
                                                          first_collision_s=crash))
                elif not attacked_any:
                    vehicles.append(scoring.score_vehicle(name, episodes[name], attacked=False, run_end_s=run_end,
                                                          first_collision_s=crash))
            run = scoring.score_run(vehicles, first_collision_s=crash)
            rows.append({
                "attacker_type": code, "attack": code_name(code), "detector": det.name, "positives": len(pos),
                "negatives": len(negatives), "tp": tp, "fp": fp, "fn": len(pos) - tp, "precision": precision, "recall": recall,
                "f1": _f1(precision, recall), "weighted_recall": wrecall, "weighted_f1": _f1(precision, wrecall),
                "attacked_streams": run.attacked, "detectable": run.detectable, "detected": run.detected, "tpr": run.tpr,
                "first_latency_s": run.latency_s, "median_latency_s": run.median_latency_s, "negative_streams": run.negatives,
                "false_positive_streams": run.false_positives, "fpr": run.fpr,
            })
    return rows


def score_logs(paths: Sequence[Path], detectors: Sequence[Detector] | None = None) -> list[dict]:
    """Score the detectors over one or several logs (pooled; streams kept apart per log)."""
    with gc_paused():
        messages: list[LogMessage] = []
        for i, path in enumerate(paths):
            messages += read_log(Path(path), prefix=f"{i}:" if len(paths) > 1 else "")
        if not messages:
            raise ConfigError(str(paths[0]), "LOGS", "holds no type 3 record")
        return score_messages(messages, detectors)
