"""The files beside a message log's traces that our writer adds (sumo_attacks/run/messages.py):
`receivers.json` (which trace file is whose, and each receiver's IDM parameters) and
`consequences.csv` (each message's severity and collision time), read and checked: a field of the
wrong type is a ConfigError naming the file and the field, not a traceback."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

from sumo_attacks.core import severity
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.idm import IdmParams

_IDM_FIELDS = tuple(f.name for f in dataclasses.fields(IdmParams))


def read_receivers(path: Path) -> tuple[dict[str, str], dict[str, IdmParams]]:
    """receivers.json: (trace file name -> receiver id, receiver id -> its IDM parameters)."""
    try:
        meta = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), "", f"cannot be read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(str(path), "", f"not valid JSON ({exc})") from None
    except RecursionError:
        raise ConfigError(str(path), "", "not valid JSON (nested too deep)") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("receivers", {}), dict):
        raise ConfigError(str(path), "receivers", "expected an object of receiver id -> {file, idm}")
    files: dict[str, str] = {}
    idm: dict[str, IdmParams] = {}
    for vid, info in (meta.get("receivers") or {}).items():
        where = f"receivers.{vid}"
        if not isinstance(info, dict) or not isinstance(info.get("file"), str) or not info["file"]:
            raise ConfigError(str(path), f"{where}.file", f"expected the name of its trace file, got {info!r}")
        files[info["file"]] = vid
        params = info.get("idm")
        if params:
            idm[vid] = _idm(params, str(path), f"{where}.idm")
    return files, idm


def _idm(params, source: str, where: str) -> IdmParams:
    if not isinstance(params, dict) or set(params) != set(_IDM_FIELDS):
        got = f"the keys {', '.join(map(str, params))}" if isinstance(params, dict) else repr(params)
        raise ConfigError(source, where, f"expected exactly {', '.join(_IDM_FIELDS)}, got {got}")
    for name in _IDM_FIELDS:
        value = params[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ConfigError(source, f"{where}.{name}", f"expected a finite number >= 0, got {value!r}")
    return IdmParams(**{name: float(params[name]) for name in _IDM_FIELDS})


def read_consequences(path: Path, truth: dict[int, dict] | None = None) -> tuple[dict[int, float], dict[int, float]]:
    """consequences.csv: (messageID -> scoring weight, 1 + its severity rank; messageID -> collision
    time in s of those that led to one); both empty when the file is not there. With `truth` (the log's
    type 4 records by messageID) each row's message must be one of them, for the same receiver and
    attackerType: else the file is another run's."""
    weights: dict[int, float] = {}
    crashes: dict[int, float] = {}
    path = Path(path)
    if not path.is_file():
        return weights, crashes
    try:
        with open(path, encoding="utf-8", newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in ("messageID", "severity") if c not in (reader.fieldnames or ())]
            if missing:
                raise ConfigError(str(path), missing[0], "missing column")
            for line, row in enumerate(reader, start=2):
                try:
                    mid = int(row["messageID"])
                except (TypeError, ValueError):
                    raise ConfigError(str(path), f"line {line}: messageID",
                                      f"expected a whole number, got {row['messageID']!r}") from None
                if row["severity"] not in severity.CLASSES:
                    raise ConfigError(str(path), f"line {line}: severity",
                                      f"expected one of {', '.join(severity.CLASSES)}, got {row['severity']!r}")
                if truth is not None:
                    _of_this_log(row, truth.get(mid), mid, path, line)
                weights[mid] = 1.0 + severity.rank(row["severity"])
                crash = row.get("collision_s")
                if crash not in (None, "", "nan"):
                    try:
                        crashes[mid] = float(crash)
                    except ValueError:
                        raise ConfigError(str(path), f"line {line}: collision_s",
                                          f"expected a time in s or nothing, got {crash!r}") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ConfigError(str(path), "", f"cannot be read ({exc})") from None
    return weights, crashes


def _of_this_log(row: dict, gt: dict | None, mid: int, path: Path, line: int) -> None:
    mine = {key: row.get(key) for key in ("receiver", "attackerType") if row.get(key) not in (None, "")}
    theirs = {key: str(gt.get(key)) for key in mine if gt is not None and key in gt}
    if gt is None or any(mine[key] != theirs[key] for key in theirs):
        what = "no type 4 record in the ground truth" if gt is None else f"{theirs} in the ground truth"
        raise ConfigError(str(path), f"line {line}: messageID", f"{mid} is {mine} here, {what}: the file is another run's")
