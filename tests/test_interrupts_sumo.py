"""`sumo-attacks run` and `sweep` under Ctrl-C, SIGTERM and a file size limit, with SUMO.

The signal is sent once SUMO has written some FCD (the run is stepping), so what is asserted is
the outcome, not a timing: exit 130 with one line, the folder's previous run byte for byte, no
temporary folder left, no process of the command left; a run whose FCD SUMO could not write
whole (`ulimit -f`) is an error, not a finished run. SIGKILL is tests/test_atomic_sumo.py.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.sumo

ROOT = Path(__file__).resolve().parents[1]
PREVIOUS = ["run", "paper-IV"]
LONG = ["run", "paper-IV", "--attack", "dpda", "--set", "delay_s=6", "--set", "simulation.duration_s=3000"]
SWEEP_TOML = """
[base]
scenario = "paper-IV"
attack = "dpda"
simulation.duration_s = 300.0
[grid]
delay_s = [4.0, 6.0, 8.0]
"""


def _cli(argv: list[str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sumo_attacks", *argv], cwd=ROOT, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)}, **kwargs)


def _everything(folder: Path) -> dict[str, bytes]:
    """Every file and folder under `folder`, hidden ones too."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"/") for p in sorted(folder.rglob("*"))}


def _alive_in_session(sid: int, wait_s: float = 10.0) -> list[str]:
    """The processes of the command's session still running (zombies aside) once multiprocessing's
    helpers (its forkserver, its resource tracker), which end when they see the command gone, had
    up to wait_s to do so."""
    deadline = time.monotonic() + wait_s
    while (alive := _session(sid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return alive


def _session(sid: int) -> list[str]:
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            alive.append(f"{stat.parent.name}: {(stat.parent / 'cmdline').read_bytes()[:120]!r}")
    return alive


@pytest.fixture(scope="module")
def previous_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("previous") / "D"
    proc = _cli([*PREVIOUS, "--out", str(out)])
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    return out


def _wait_until_stepping(out: Path, proc: subprocess.Popen, min_bytes: int = 300_000) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        if any(f.stat().st_size >= min_bytes for f in out.glob(".run-*/fcd.csv")):
            return
        time.sleep(0.02)
    raise AssertionError("the run never started stepping")


def _copy(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for p in src.iterdir():
        (dst / p.name).write_bytes(p.read_bytes())
    return dst


@pytest.mark.parametrize("signum,whole_group", [(signal.SIGINT, False), (signal.SIGTERM, False), (signal.SIGTERM, True)],
                         ids=["kill -INT PID", "kill PID", "kill -TERM -PGID"])
def test_an_interrupted_run_says_so_in_one_line_and_leaves_the_folder_as_it_was(previous_run, tmp_path, signum, whole_group):
    out = _copy(previous_run, tmp_path / "D")
    before = _everything(out)
    proc = _cli([*LONG, "--out", str(out)])
    try:
        _wait_until_stepping(out, proc)
        if whole_group:
            os.killpg(proc.pid, signum)
        else:
            os.kill(proc.pid, signum)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130 and err == "sumo-attacks: interrupted\n"
    assert _everything(out) == before  # no .run-* work folder with SUMO's FCD in it left behind
    assert _alive_in_session(proc.pid) == []


def _file_size_limit(limit: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
    return apply


def test_an_fcd_cut_at_the_file_size_limit_is_an_error_not_a_finished_run(previous_run, tmp_path):
    out = _copy(previous_run, tmp_path / "D")
    before = _everything(out)
    assert len((out / "fcd.csv").read_bytes()) > 1_000_000  # the run's FCD does not fit under the limit
    proc = _cli([*LONG[:-2], "--out", str(out)], preexec_fn=_file_size_limit(1_000_000))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert err.count("\n") == 1 and "fcd.csv reached the file size limit" in err, err
    assert _everything(out) == before


def test_ctrl_c_lets_a_sweep_finish_its_runs_in_flight_without_a_traceback(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text(SWEEP_TOML, encoding="utf-8")
    out = tmp_path / "out"
    proc = _cli(["sweep", str(study), "--out", str(out), "--workers", "1", "--no-progress"])
    try:
        deadline = time.monotonic() + 120
        while not any(f.stat().st_size > 100_000 for f in (out / "runs").glob(".*/.run-*/fcd.csv")):
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the terminal signals every process of the group
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert err.splitlines()[-1] == "sumo-attacks: interrupted"
    runs = [p for p in (out / "runs").iterdir()]
    assert [p.name for p in runs if p.name.startswith(".")] == []  # the run in flight finished and was published
    assert len(runs) == 1 and json.loads((runs[0] / "run.json").read_text())["status"] == "ok"
    assert _alive_in_session(proc.pid) == []
