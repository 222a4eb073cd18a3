"""Publishing a finished run: its outputs replace the run folder's previous contents in one step.

Every output of the new run (run.json last) is first written into a hidden staging folder; the
staging folder is then swapped with the run folder in one atomic rename (Linux
`renameat2(RENAME_EXCHANGE)`), and the previous contents, now in the staging folder's place,
are removed. A kill at any moment leaves the run folder holding either the previous complete
run or the new complete run (docs/outputs.md); a Ctrl-C or SIGTERM while the folders are swapped
takes effect once the swap and the removal are done, so it leaves nothing beside the run folder. Entries of the run folder that no run writes
(a user's own files) are carried into the new folder as hard links; outputs of the previous run
that the new run does not write are not, so a folder never mixes two runs.

Where the swap is not possible (no renameat2, a filesystem without RENAME_EXCHANGE, a run
folder that is a mount point) the outputs are moved in one by one after the previous run.json
is removed: the folder then never shows a mix of two runs as finished, but a kill while
publishing leaves it unfinished.
"""

from __future__ import annotations

import ctypes
import errno
import logging
import os
import shutil
import tempfile
import uuid
from pathlib import Path
from typing import Sequence

from sumo_attacks.core.interrupts import deferred_interrupts
from sumo_attacks.run.outputs import collisions_csv, csv_text, json_text, metrics_csv, move_atomic, write_text_atomic

log = logging.getLogger(__name__)

SUMOCFG_METRICS_COLUMNS = ("group", "phase", "start_s", "end_s", "v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s",
                           "vehicles", "valid")

#: every file a run may write into its folder (sumo_attacks/run/devices.py, detection.py,
#: mitigation.py); anything else in a run folder is the user's and survives a new run
RUN_OUTPUTS = frozenset({"run.json", "fcd.xml", "fcd.xml.gz", "collisions.csv", "metrics.csv", "sumo.log", "energy.csv",
                         "ssm.xml", "emissions.xml", "detection.csv", "detection_summary.csv", "mitigation.csv",
                         "severity.csv", "platoon.csv", "fallback.csv", "messages", "fcd.csv", "fcd.csv.gz",
                         "sumo-outputs"})

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2
#: errors of renameat2 that mean "not possible here" (the fallback publishes file by file)
_NO_EXCHANGE = {errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP, errno.EXDEV, errno.EPERM}


def exchange_folders(a: Path, b: Path) -> bool:
    """Swap two folders atomically (Linux renameat2 RENAME_EXCHANGE); False where that is not possible."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):  # not Linux, or a libc without renameat2 (glibc < 2.28)
        return False
    renameat2.argtypes = (ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint)
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in _NO_EXCHANGE:
        return False
    raise OSError(code, os.strerror(code), str(a), None, str(b))


def staging_folder(work: Path) -> Path:
    """A new hidden staging folder inside `work`, with the usual permissions (mkdtemp makes 0700)."""
    stage = Path(tempfile.mkdtemp(prefix=".publish-", dir=work))
    os.chmod(stage, 0o777 & ~_umask())
    return stage


def publish_staged(stage: Path, out_dir: Path) -> None:
    """Make the finished staging folder (run.json written last) `out_dir` at once, the user's own
    entries carried over and the previous run's outputs gone (the module's docstring)."""
    _carry_user_entries(out_dir, stage)
    with deferred_interrupts():  # Ctrl-C or SIGTERM now takes effect once the folder is published whole
        if not _swap_in(stage, out_dir):
            log.debug("%s: no atomic folder swap here; publishing file by file", out_dir)
            _publish_file_by_file(stage, out_dir)
            shutil.rmtree(stage, ignore_errors=True)


def publish_run(out_dir: Path, work: Path, summary: dict, collisions, measured, observers: Sequence, first: float | None) -> None:
    """Write the run's outputs into a staging folder inside `work`, then make it `out_dir` at once."""
    out_dir = Path(out_dir)
    stage = staging_folder(work)
    if measured.devices is not None:
        measured.devices.publish(stage, work, measured.energy_rows)
    for observer in observers:
        if hasattr(observer, "describe"):  # recorded, so run.json says e.g. that a run was mitigated
            summary.setdefault("controllers", []).append(observer.describe())
        if hasattr(observer, "finish"):
            observer.finish(stage, first, collisions)
    if measured.fcd_file is not None:  # the FCD in the format and form the run keeps (csv, xml, .gz)
        move_atomic(work / measured.fcd_file, stage / measured.fcd_file)
    if (work / "sumo.log").is_file():
        move_atomic(work / "sumo.log", stage / "sumo.log")
    if (work / "sumo-outputs").is_dir():  # a sweep run's copies of its configuration's outputs (run/sumo_outputs.py)
        os.replace(work / "sumo-outputs", stage / "sumo-outputs")
    write_text_atomic(stage / "collisions.csv", collisions_csv(collisions))
    if measured.metrics_rows is not None:
        write_text_atomic(stage / "metrics.csv", csv_text(SUMOCFG_METRICS_COLUMNS, measured.metrics_rows))
    elif measured.device_rows is not None:
        from sumo_attacks.run.devices import metrics_csv_with_devices  # lazy: loads numpy

        write_text_atomic(stage / "metrics.csv", metrics_csv_with_devices(measured.metrics, measured.device_rows))
    elif measured.metrics:
        write_text_atomic(stage / "metrics.csv", metrics_csv(measured.metrics))
    write_text_atomic(stage / "run.json", json_text(summary))
    publish_staged(stage, out_dir)


def _swap_in(stage: Path, out_dir: Path) -> bool:
    """Move the complete staging folder out of the run folder (beside it) and swap the two."""
    target = Path(os.path.realpath(out_dir))
    beside = target.with_name(f".{target.name}.swap-{uuid.uuid4().hex[:8]}")
    try:
        os.rename(stage, beside)
    except OSError as exc:
        if exc.errno in (errno.EXDEV, errno.EACCES, errno.EPERM, errno.EBUSY):  # a mount point, a read-only parent
            return False
        raise
    try:
        swapped = exchange_folders(beside, target)
    except OSError:  # renameat2 failed: nothing was swapped
        os.rename(beside, stage)  # back where the run's cleanup removes it; the folder is as it was
        raise
    if not swapped:
        os.rename(beside, stage)  # nothing visible has changed: publish file by file from where it was
        return False
    # `beside` now holds the previous contents (and the finished work folder): gone
    shutil.rmtree(beside, ignore_errors=True)
    return True


def _carry_user_entries(out_dir: Path, stage: Path) -> None:
    """Hard-link (or copy) into the staging folder what the user keeps in the run folder."""
    for entry in sorted(out_dir.iterdir()):
        if _ours(entry.name) or entry.name in RUN_OUTPUTS or (stage / entry.name).exists():
            continue  # our own temporaries; the previous run's outputs; what the new run wrote always wins
        dest = stage / entry.name
        if entry.is_dir() and not entry.is_symlink():
            shutil.copytree(entry, dest, symlinks=True, copy_function=_link_or_copy)
        else:
            _link_or_copy(entry, dest)


def _ours(name: str) -> bool:
    """A temporary of ours: a run's work folder (`.run-*`, of this run or a killed one), a staging folder
    (`.publish-*`: attach stages in the run folder itself) or an atomic write's `.NAME.*.part`. Other
    hidden entries are the user's (before: a `.git` or `.gitignore` in the run folder was dropped with
    the previous contents)."""
    return name.startswith((".run-", ".publish-")) or (name.startswith(".") and name.endswith(".part"))


def _link_or_copy(src, dst) -> None:
    if os.path.islink(src):
        os.symlink(os.readlink(src), dst)
        return
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _publish_file_by_file(stage: Path, out_dir: Path) -> None:
    """The fallback: the previous run.json first (the folder is unfinished from then on), run.json last."""
    (out_dir / "run.json").unlink(missing_ok=True)
    names = sorted(p.name for p in stage.iterdir() if p.name in RUN_OUTPUTS and p.name != "run.json")
    for old in RUN_OUTPUTS - set(names):  # the previous run's outputs this run does not write
        if old != "run.json" and (out_dir / old).is_file():
            (out_dir / old).unlink()
        elif (out_dir / old).is_dir():
            shutil.rmtree(out_dir / old)
    for name in (*names, "run.json"):
        if (stage / name).is_file():
            move_atomic(stage / name, out_dir / name)
        elif (stage / name).is_dir():  # e.g. messages/: replaced whole
            shutil.rmtree(out_dir / name, ignore_errors=True)
            os.replace(stage / name, out_dir / name)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
