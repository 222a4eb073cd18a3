"""V2X message logs of a run in the VeReMi Extension layout (`--messages veremi`; docs/messages.md).

`MessageLogObserver` is a step observer. At the configured rate it logs, for every receiver (the
ring's ACC vehicles and every taken-over vehicle), its own state (a type 2 record) and the
beacon it receives about the vehicle it believes is its leader (SUMO's leader of it), as the
attack made it appear (a type 3 record), next to the sender's true state (a type 4 ground-truth
record with the same messageID and its `attackerType`: the attack's code while the receiver is
taken over inside its window, 0 otherwise). After the run it writes, into DIR/messages/:
- `traceJSON-<receiver>-<receiver>-A<code>-0-0.json` per receiver (JSON lines, type 2 and 3);
- `traceGroundTruthJSON-0.json` (JSON lines, type 4);
- `consequences.csv`: per messageID, what followed for its receiver over the next
  `horizon_s` seconds (min gap, min TTC, peak deceleration, collision, severity class);
- `receivers.json`: each receiver's trace file and IDM parameters (the model-based detector).
With `--messages veremi-gz` the two kinds of JSON-lines files are gzip-compressed (`.json.gz`, about
a fifth of the size); `sumo-attacks detect` reads either.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from sumo_attacks.core import severity
from sumo_attacks.core.attacker_types import GENUINE
from sumo_attacks.core.idm import IdmParams
from sumo_attacks.core.perception import Perceived, Perception
from sumo_attacks.run.outputs import csv_text, write_gzip_atomic, write_text_atomic

MESSAGES_DIR = "messages"
GZIP_SUFFIX = ".gz"  # of the trace and ground-truth files with `--messages veremi-gz` (run/config.py: MESSAGE_FORMATS)
DEFAULT_RATE_HZ = 10.0  # [Hz] the beacon rate (ETSI CAM / VeReMi: 10 Hz at most)
CONSEQUENCE_HORIZON_S = 5.0  # [s] how far ahead a message's consequence is measured
GROUND_TRUTH_FILE = "traceGroundTruthJSON-0.json"
CONSEQUENCES_FILE = "consequences.csv"
RECEIVERS_FILE = "receivers.json"
CONSEQUENCE_COLUMNS = ("messageID", "receiver", "rcvTime", "attackerType", "horizon_s", "min_gap_m", "min_ttc_s",
                       "peak_decel_mps2", "collision", "collision_s", "severity")
_ZERO = [0.0, 0.0, 0.0]


def trace_file_name(receiver: str, code: int, compressed: bool = False) -> str:
    """The receiver's trace file. An id with characters a file name should not hold has them replaced,
    and a short digest of the id added, so that ids replaced alike (`a-1`, `a:1`) keep files of their own."""
    safe = re.sub(r"[^A-Za-z0-9_.]", "_", receiver)
    if safe != receiver or safe.startswith("."):
        safe = f"{safe}_{hashlib.sha1(receiver.encode('utf-8')).hexdigest()[:8]}"
    return f"traceJSON-{safe}-{safe}-A{code}-0-0.json" + (GZIP_SUFFIX if compressed else "")


@dataclass
class _Sample:  # one receiver at one beacon instant: what the consequences are measured on
    time_s: float
    gap_m: float
    closing_mps: float  # own speed - leader speed
    speed_mps: float
    message_id: int | None


@dataclass
class MessageLogObserver:
    code: int  # the attackerType of the records the attack manipulated
    receivers: Sequence[str] = ()  # always logged (the ring's ACC vehicles); taken-over vehicles are added
    rate_hz: float = DEFAULT_RATE_HZ
    lookahead_m: float = 1000.0
    idm_for: Callable[[str], IdmParams] | None = None
    horizon_s: float = CONSEQUENCE_HORIZON_S
    message_format: str = "veremi"  # run/config.py MESSAGE_FORMATS: "veremi-gz" writes the JSON-lines files gzipped

    _next_s: float = field(default=-math.inf, init=False)
    _pending: dict = field(default_factory=dict, init=False)  # vid -> (truth, received) from the controller this step
    _traces: dict = field(default_factory=dict, init=False)  # vid -> [record]
    _truth: list = field(default_factory=list, init=False)  # type 4 records
    _series: dict = field(default_factory=dict, init=False)  # vid -> [_Sample]
    _last_claim: dict = field(default_factory=dict, init=False)  # vid -> (time, claimed speed)
    _attacked: set = field(default_factory=set, init=False)
    _idm: dict = field(default_factory=dict, init=False)
    _message_id: int = field(default=0, init=False)

    def attach(self, controller) -> None:
        if controller is None:
            return
        if self.idm_for is None:  # the IDM parameters the controller reads (a --sumocfg run's: from SUMO)
            self.idm_for = controller.idm_for
        def on_command(vid: str, truth: Perception, received: Perceived, accel: float) -> None:
            if truth.time_s >= self._next_s - 1e-9:
                self._pending[vid] = (truth, received)

        controller.add_command_hook(on_command)

    def after_step(self, session) -> None:
        t = session.time_s
        if t < self._next_s - 1e-9:
            return
        pending, self._pending = self._pending, {}
        for vid, (truth, received) in sorted(pending.items()):
            self._log(session, vid, truth, received, self.code)
        for vid in self.receivers:
            if vid in pending:
                continue
            truth = session.perceive(vid, 1, self.lookahead_m)
            if truth is not None:
                self._log(session, vid, truth, Perceived.truth(truth), GENUINE)
        self._next_s = (math.floor(t * self.rate_hz + 1e-6) + 1) / self.rate_hz

    # records ------------------------------------------------------------------------------------
    def _log(self, session, vid: str, truth: Perception, received: Perceived, code: int) -> None:
        t = truth.time_s
        x, y, angle, accel = session.kinematics(vid)
        h = _heading(angle)
        own = truth.speed_mps
        trace = self._traces.setdefault(vid, [])
        if vid not in self._idm and self.idm_for is not None:
            try:
                self._idm[vid] = dataclasses.asdict(self.idm_for(vid))
            except Exception:  # a vehicle SUMO models otherwise: the reader takes its defaults
                self._idm[vid] = None
        trace.append({"type": 2, "rcvTime": t, "pos": [x, y, 0.0], "pos_noise": _ZERO, "spd": _vec(own, h),
                      "spd_noise": _ZERO, "acl": _vec(accel, h), "acl_noise": _ZERO, "hed": [h[0], h[1], 0.0],
                      "hed_noise": _ZERO})
        if len(truth.chain) < 2:
            self._series.setdefault(vid, []).append(_Sample(t, math.inf, 0.0, own, None))
            return
        sender = truth.chain[1]
        sx, sy, sangle, saccel = session.kinematics(sender.vehicle_id)
        sh = _heading(sangle)
        mid = self._message_id = self._message_id + 1
        self._series.setdefault(vid, []).append(_Sample(t, truth.gap_m, own - sender.speed_mps, own, mid))
        truth_record = {"type": 4, "sendTime": t, "sender": sender.vehicle_id, "senderPseudo": sender.vehicle_id,
                        "messageID": mid, "pos": [sx, sy, 0.0], "pos_noise": _ZERO, "spd": _vec(sender.speed_mps, sh),
                        "spd_noise": _ZERO, "acl": _vec(saccel, sh), "acl_noise": _ZERO, "hed": [sh[0], sh[1], 0.0],
                        "hed_noise": _ZERO, "attackerType": code, "receiver": vid, "gap": truth.gap_m, "ownSpd": own,
                        "forced": received.forced_speed_mps is not None}
        self._truth.append(truth_record)
        if code != GENUINE:
            self._attacked.add(vid)
        if not math.isfinite(received.gap_m):
            truth_record["lost"] = True  # the attack made the beacon not arrive (no type 3 record)
            return
        claimed_speed = received.speed_mps + received.relative_speed_mps
        shift = received.gap_m - truth.gap_m
        if code == GENUINE:
            claimed_accel = saccel
        else:  # what the falsified speeds imply, on this receiver's stream
            last = self._last_claim.get(vid)
            claimed_accel = (claimed_speed - last[1]) / (t - last[0]) if last and t > last[0] else 0.0
        self._last_claim[vid] = (t, claimed_speed)
        trace.append({"type": 3, "rcvTime": t, "sendTime": t, "sender": sender.vehicle_id,
                      "senderPseudo": sender.vehicle_id, "messageID": mid,
                      "pos": [sx + shift * sh[0], sy + shift * sh[1], 0.0], "pos_noise": _ZERO,
                      "spd": _vec(claimed_speed, sh), "spd_noise": _ZERO, "acl": _vec(claimed_accel, sh),
                      "acl_noise": _ZERO, "hed": [sh[0], sh[1], 0.0], "hed_noise": _ZERO,
                      "gap": received.gap_m, "ownSpd": received.speed_mps})

    # output -------------------------------------------------------------------------------------
    def describe(self) -> dict:
        return {"kind": "messages", "format": self.message_format, "rate_hz": self.rate_hz, "attackerType": self.code,
                "horizon_s": self.horizon_s, "receivers": len(self._traces), "messages": self._message_id}

    def finish(self, out_dir: Path, first_collision_s: float | None, collisions: Sequence = ()) -> None:
        folder = Path(out_dir) / MESSAGES_DIR
        files = {}
        compressed = self.message_format == "veremi-gz"
        write = write_gzip_atomic if compressed else write_text_atomic
        for vid, records in sorted(self._traces.items()):
            name = trace_file_name(vid, self.code if vid in self._attacked else GENUINE, compressed)
            files[vid] = name
            write(folder / name, _jsonl(records))
        write(folder / (GROUND_TRUTH_FILE + (GZIP_SUFFIX if compressed else "")), _jsonl(self._truth))
        codes = {r["messageID"]: r["attackerType"] for r in self._truth}
        rows = []
        for vid, series in sorted(self._series.items()):
            rows += consequences(vid, series, collisions, self.horizon_s, codes)
        rows.sort(key=lambda r: r["messageID"])
        write_text_atomic(folder / CONSEQUENCES_FILE, csv_text(CONSEQUENCE_COLUMNS, rows))
        receivers = {vid: {"file": files[vid], "idm": self._idm.get(vid)} for vid in files}
        write_text_atomic(folder / RECEIVERS_FILE, json.dumps({"format": self.message_format, "rate_hz": self.rate_hz,
                                                               "receivers": receivers}, indent=2, sort_keys=True) + "\n")


def consequences(vid: str, series: Sequence[_Sample], collisions: Sequence, horizon_s: float, codes: dict) -> list[dict]:
    """Per message of one receiver: min gap, min TTC, peak deceleration and collision within the horizon."""
    hits = sorted(c.time_s for c in collisions if vid in (str(c.collider), str(c.victim)))
    out = []
    n = len(series)
    j = 0
    for i, s in enumerate(series):
        if s.message_id is None:
            continue
        if j < i:
            j = i
        while j + 1 < n and series[j + 1].time_s <= s.time_s + horizon_s + 1e-9:
            j += 1
        window = series[i:j + 1]
        min_gap = min(w.gap_m for w in window)
        ttcs = [w.gap_m / w.closing_mps for w in window if w.closing_mps > 1e-9 and math.isfinite(w.gap_m)]
        decel = 0.0
        for a, b in zip(window, window[1:]):
            if b.time_s > a.time_s:
                decel = max(decel, (a.speed_mps - b.speed_mps) / (b.time_s - a.time_s))
        crash = next((c for c in hits if s.time_s - 1e-9 <= c <= s.time_s + horizon_s + 1e-9), None)
        out.append({"messageID": s.message_id, "receiver": vid, "rcvTime": s.time_s, "attackerType": codes.get(s.message_id, 0),
                    "horizon_s": horizon_s, "min_gap_m": max(min_gap, 0.0) if math.isfinite(min_gap) else math.inf,
                    "min_ttc_s": max(min(ttcs), 0.0) if ttcs else math.inf, "peak_decel_mps2": decel,
                    "collision": crash is not None, "collision_s": crash if crash is not None else math.nan,
                    "severity": severity.classify(decel, crash is not None)})
    return out


def _heading(angle_deg: float) -> tuple[float, float]:
    """SUMO's angle (degrees, 0 north, clockwise) as a unit vector (x east, y north)."""
    a = math.radians(angle_deg)
    return math.sin(a), math.cos(a)


def _vec(value: float, h: tuple[float, float]) -> list[float]:
    return [value * h[0], value * h[1], 0.0]


def _jsonl(records: list[dict]) -> str:
    return "".join(json.dumps(r, allow_nan=True) + "\n" for r in records)
