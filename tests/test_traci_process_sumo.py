"""The sumo process of a traci run dies with the process that started it (Linux).

A sumo started with --remote-port waits for its client for ever: killed (SIGKILL) before it
connected, the run's process left it running, reparented to init (sumo_attacks/sumo/connection.py,
die_with_this_process). Killed later, the closed socket ends it too. The command runs in a session of
its own, so every process it started, sumo included, is found by that session after the kill.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.sumo, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux's /proc")]

ROOT = Path(__file__).resolve().parents[1]
LONG = ["run", "paper-IV", "--attack", "dpda", "--set", "delay_s=6", "--set", "simulation.duration_s=3000", "--backend", "traci"]


def _session(sid: int) -> list[tuple[int, int, str]]:
    """(pid, parent pid, program) of the session's live processes (zombies aside)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            program = (stat.parent / "cmdline").read_bytes().split(b"\0")[0].decode(errors="replace")
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            found.append((int(stat.parent.name), int(fields[1]), program))
    return found


def _sumo_of(proc: subprocess.Popen) -> tuple[int, int]:
    """(pid, parent pid) of the command's sumo, as soon as it exists."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        sumo = [(pid, ppid) for pid, ppid, program in _session(proc.pid) if Path(program).name == "sumo"]
        if sumo:
            return sumo[0]
    raise AssertionError("the run never started sumo")


def _left_after(sid: int, wait_s: float = 10.0) -> list[tuple[int, int, str]]:
    """The session's processes still alive once they had up to wait_s to end (multiprocessing's
    helpers end when they see the command gone)."""
    deadline = time.monotonic() + wait_s
    while (alive := _session(sid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return alive


@pytest.mark.parametrize("victim, when", [("cli", "start"), ("run", "start"), ("cli", "stepping")])
def test_no_sumo_outlives_a_killed_traci_run(tmp_path, victim, when):
    """SIGKILL to the CLI, or to the run's own process (the CLI's child, sumo's parent), the moment sumo
    exists (before it connected) or once it steps: no process of the command is left, sumo included."""
    out = tmp_path / "D"
    proc = subprocess.Popen([sys.executable, "-m", "sumo_attacks", *LONG, "--out", str(out)], cwd=ROOT,
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        sumo, run_process = _sumo_of(proc)
        if when == "stepping":
            deadline = time.monotonic() + 120
            while not any(f.stat().st_size > 100_000 for f in out.glob(".run-*/fcd.csv")):
                assert time.monotonic() < deadline and proc.poll() is None, "the run never started stepping"
                time.sleep(0.02)
        os.kill(proc.pid if victim == "cli" else run_process, signal.SIGKILL)
        left = _left_after(proc.pid)
    finally:
        for pid, _, _ in _session(proc.pid):  # never leave anything behind, whatever the outcome
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.communicate(timeout=60)
    assert run_process != proc.pid  # sumo is the run's process's child, not the CLI's
    assert left == [], left
