"""A SUMO that dies under a run (signal) is a one-line error with exit 1, and loses nothing.

`sumo-attacks run` runs the simulation in a child process (sumo_attacks/run/isolation.py). Two
ways to take SUMO down: SIGKILL of that child from outside while SUMO steps, and a tiny plug-in
(a step observer) that sends the process SIGSEGV or SIGABRT at t = 5 s, as SUMO's own crash would.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.sumo

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["run", "paper-IV", "--set", "simulation.duration_s=30", "--set", "phases.pre=[0.0, 10.0]",
         "--set", "phases.during=[10.0, 20.0]", "--set", "phases.post=[20.0, 30.0]",
         "--set", "attack.window_s=[10.0, 20.0]"]
LONG = ["run", "paper-IV", "--attack", "dpda", "--set", "delay_s=6", "--set", "simulation.duration_s=3000"]


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _cli(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sumo_attacks", *argv], cwd=ROOT, stdin=subprocess.DEVNULL, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _visible(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and not p.name.startswith(".")}


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(stat.parent.name))
        except (OSError, ValueError, IndexError):
            continue
    return out


def _finished(out: Path) -> dict[str, bytes]:
    proc = _cli([*SHORT, "--out", str(out)])
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    return _visible(out)


@pytest.mark.parametrize("previous_run", [True, False])
def test_sigkill_of_the_run_process_is_a_one_line_error(tmp_path, previous_run):
    out = tmp_path / "out"
    previous = _finished(out) if previous_run else {}
    proc = _cli([*LONG, "--out", str(out)])
    try:
        deadline = time.monotonic() + 60
        while not any(f.stat().st_size > 200_000 for f in out.glob(".run-*/fcd.csv")):  # SUMO is stepping
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.05)
        (child,) = _children(proc.pid)
        os.kill(child, signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("sumo-attacks: error: SUMO crashed: the run's process was killed by SIGKILL"), err
    log = Path(lines[0].split("SUMO's log: ")[1].split(";")[0])
    assert log.is_file() and log.parent.parent == out and log.parent.name.startswith(f".run-{child}-")
    assert ("keeps its previous run" if previous_run else "holds no finished run") in lines[0]
    assert _visible(out) == previous  # the previous run byte for byte, or nothing that looks finished


CRASH_AT = textwrap.dedent(
    """
    import os, signal, sys
    from pathlib import Path
    from sumo_attacks.core.errors import SimulationError
    from sumo_attacks.run.config import from_settings
    from sumo_attacks.run.isolation import run_isolated

    class CrashAt:
        "A tiny plug-in: at t >= at_s it takes the process down with the signal SUMO's own crash sends."
        def __init__(self, at_s, signum):
            self.at_s, self.signum = at_s, signum
        def after_step(self, session):
            if session.time_s >= self.at_s:
                os.kill(os.getpid(), self.signum)

    out, signum = Path(sys.argv[1]), getattr(signal, sys.argv[2])
    config = from_settings({"scenario": "paper-IV"}, "test")
    try:
        run_isolated(config, out, observers=[CrashAt(5.0, signum)])
    except SimulationError as exc:
        print(exc)
        sys.exit(exc.exit_code)
    print("no crash")
    """
)


@pytest.mark.parametrize("signame", ["SIGSEGV", "SIGABRT"])
def test_a_crash_inside_the_run_is_reported_and_the_caller_survives(tmp_path, signame):
    out = tmp_path / "out"
    previous = _finished(out)
    done = subprocess.run([sys.executable, "-c", CRASH_AT, str(out), signame], cwd=ROOT, env=_env(), capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 1, done.stderr  # the caller lives on and reports; it was not killed
    message = done.stdout.strip()
    assert message.startswith(f"SUMO crashed: the run's process was killed by {signame}"), message
    log = Path(message.split("SUMO's log: ")[1].split(";")[0])
    assert log.is_file() and log.parent.parent == out
    assert _visible(out) == previous


def test_rerun_reports_changed_package_versions(tmp_path):
    out = tmp_path / "out"
    _finished(out)
    record = json.loads((out / "run.json").read_text())
    versions = record["package_versions"]
    assert set(versions) == {"eclipse-sumo", "libsumo", "sumolib", "traci", "pyarrow"}
    assert len({versions[n] for n in ("eclipse-sumo", "libsumo", "sumolib", "traci")}) == 1
    now = versions["libsumo"]
    record["package_versions"] = {**versions, "libsumo": "0.0.1"}
    (out / "run.json").write_text(json.dumps(record))
    proc = _cli(["rerun", str(out)])
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err  # the outputs are identical; the note says what changed
    assert err.strip() == f"sumo-attacks: note: package versions differ from the run's: libsumo 0.0.1 then, {now} now"


SHORT_SETTINGS = {"scenario": "paper-IV", "attack": "dpda", "delay_s": 6.0, "simulation.duration_s": 30.0,
                  "phases.pre": [0.0, 10.0], "phases.during": [10.0, 20.0], "phases.post": [20.0, 30.0],
                  "attack.window_s": [10.0, 20.0]}

API_CRASH = textwrap.dedent(
    """
    import os, signal, sys
    from sumo_attacks import api
    from sumo_attacks.core.errors import SimulationError
    import sumo_attacks.run.runner as runner

    def crash(*args, **kwargs):  # the run's process dies as SUMO's own crash would take it down
        os.kill(os.getpid(), signal.SIGSEGV)

    runner.run = crash  # the child is forked from here (no libsumo loaded), so it runs this
    try:
        api.run({"scenario": "paper-IV"}, sys.argv[1], isolated=True)
    except SimulationError as exc:
        print(exc)
        sys.exit(exc.exit_code)
    print("no crash")
    """
)


def test_api_run_isolated_gives_the_same_result_in_a_child_process(tmp_path):
    from sumo_attacks import api
    from sumo_attacks.run.isolation import IsolatedRun

    here = api.run(SHORT_SETTINGS, tmp_path / "here")
    there = api.run(SHORT_SETTINGS, tmp_path / "there", isolated=True)
    assert isinstance(there, IsolatedRun) and not isinstance(here, IsolatedRun)
    assert [m.row() for m in there.metrics] == [m.row() for m in here.metrics]
    assert there.attacked == here.attacked and there.summary["commands"] == here.summary["commands"] > 0
    assert (tmp_path / "there" / "metrics.csv").read_text() == (tmp_path / "here" / "metrics.csv").read_text()


def test_api_run_isolated_survives_a_crash_of_the_run(tmp_path):
    done = subprocess.run([sys.executable, "-c", API_CRASH, str(tmp_path / "out")], cwd=ROOT, env=_env(), capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 1, done.stderr  # the caller lives on and reports
    assert done.stdout.strip().startswith("SUMO crashed: the run's process was killed by SIGSEGV"), done.stdout


def test_api_run_refuses_an_isolated_that_is_not_a_flag(tmp_path):
    from sumo_attacks import api
    from sumo_attacks.core.errors import ConfigError

    with pytest.raises(ConfigError) as exc:
        api.run(SHORT_SETTINGS, tmp_path / "x", isolated="yes")
    assert exc.value.field == "isolated" and not (tmp_path / "x").exists()
