"""Ctrl-C and SIGTERM, without SUMO: what is held back, what is counted once, who handles it.

The signals are sent by the test to its own process (or to a child it started, once that child
says it is ready), so nothing depends on timing. The runs under real signals are
tests/test_interrupts_sumo.py.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

from sumo_attacks.campaigns.executors import LocalExecutor
from sumo_attacks.core.errors import SimulationError
from sumo_attacks.core.interrupts import deferred_interrupts, interrupt_once
from sumo_attacks.run import publish
from sumo_attacks.run.isolation import stop_child
from sumo_attacks.sumo import written

ROOT = Path(__file__).resolve().parents[1]


def test_an_interrupt_while_deferred_takes_effect_after_the_block():
    done = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            done.append("the rest of the block")
    assert done == ["the rest of the block"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def _twice_interrupted(ready) -> None:
    interrupt_once()
    try:
        ready.send("ready")
        signal.pause()
    except KeyboardInterrupt:
        os.kill(os.getpid(), signal.SIGINT)  # the second one (the terminal's and the parent's): ignored
        os.kill(os.getpid(), signal.SIGTERM)
        os._exit(42)
    os._exit(1)


def test_the_first_stop_signal_interrupts_and_later_ones_are_ignored(capfd):
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_twice_interrupted, args=(send,))
    child.start()
    assert receive.recv() == "ready"
    os.kill(child.pid, signal.SIGTERM)
    child.join(30)
    assert child.exitcode == 42
    assert "race condition" not in capfd.readouterr().err


def _run_folder(path: Path, text: str) -> Path:
    path.mkdir()
    (path / "run.json").write_text(json.dumps({"run": text}))
    (path / "fcd.csv").write_text(text)
    return path


@pytest.mark.parametrize("when", ["before", "after"])
def test_an_interrupt_at_the_folder_swap_leaves_one_whole_run_and_nothing_beside_it(tmp_path, monkeypatch, when):
    out = _run_folder(tmp_path / "D", "previous")
    stage = publish.staging_folder(out)
    (stage / "run.json").write_text(json.dumps({"run": "new"}))
    (stage / "fcd.csv").write_text("new")
    real = publish.exchange_folders

    def exchange(a, b):  # Ctrl-C just before or just after the swap itself
        if when == "before":
            os.kill(os.getpid(), signal.SIGINT)
        swapped = real(a, b)
        if when == "after":
            os.kill(os.getpid(), signal.SIGINT)
        return swapped

    monkeypatch.setattr(publish, "exchange_folders", exchange)
    with pytest.raises(KeyboardInterrupt):
        publish.publish_staged(stage, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]  # no .D.swap-* holding a run beside it
    assert sorted(p.name for p in out.iterdir()) == ["fcd.csv", "run.json"]
    assert json.loads((out / "run.json").read_text()) == {"run": "new"} and (out / "fcd.csv").read_text() == "new"


def test_a_swap_that_fails_leaves_nothing_beside_the_folder(tmp_path, monkeypatch):
    out = _run_folder(tmp_path / "D", "previous")
    stage = publish.staging_folder(out)
    (stage / "run.json").write_text("{}")

    def refuse(a, b):
        raise OSError(5, "Input/output error", str(a))

    monkeypatch.setattr(publish, "exchange_folders", refuse)
    with pytest.raises(OSError):
        publish.publish_staged(stage, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]
    assert json.loads((out / "run.json").read_text()) == {"run": "previous"}


@pytest.mark.parametrize("case", ["at the size limit", "a line cut", "an XML cut", "whole"])
def test_an_output_sumo_cut_short_is_refused(tmp_path, monkeypatch, case):
    work = tmp_path / "work"
    work.mkdir()
    (work / "fcd.csv").write_bytes(b"t;id\n0.0;1\n0.1;1" if case == "a line cut" else b"t;id\n0.0;1\n")
    (work / "collisions.xml").write_text("<collisions>\n" + ("" if case == "an XML cut" else "</collisions>\n"))
    monkeypatch.setattr(written, "file_size_limit", lambda: 16 if case == "at the size limit" else None)
    if case == "whole":
        written.check_written(work, tmp_path / "D")
        return
    with pytest.raises(SimulationError, match="cut short|ends in the middle"):
        written.check_written(work, tmp_path / "D")


@dataclass(frozen=True)
class Task:
    run_id: str


def interrupted_by_the_terminal(task: Task) -> str:
    """A run that gets the Ctrl-C the terminal sends to every process of its group."""
    os.kill(os.getpid(), signal.SIGINT)
    return f"{task.run_id} finished"


def _failed(task: Task, error: str) -> str:
    return f"{task.run_id} failed: {error}"


def test_a_worker_leaves_ctrl_c_to_the_sweep_and_finishes_its_run():
    with LocalExecutor(1, interrupted_by_the_terminal, _failed, timeout_s=60) as pool:
        results = list(pool.map_unordered([Task("a")]))
    assert results == ["a finished"]


def _cleans_up_when_told(send, marker: str) -> None:
    interrupt_once()
    try:
        send.send("ready")
        signal.pause()
    except KeyboardInterrupt:
        Path(marker).write_text("cleaned up")
        os._exit(130)


def test_an_interrupt_only_the_parent_got_is_passed_on_to_the_run(tmp_path):
    """`kill -INT PID` (or SIGTERM) reaches the CLI only: its run is told to stop and clean up, not
    waited for and then killed."""
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    marker = tmp_path / "marker"
    child = ctx.Process(target=_cleans_up_when_told, args=(send, str(marker)))
    child.start()
    send.close()
    assert receive.recv() == "ready"
    stop_child(child, receive, 30.0)
    assert child.exitcode == 130 and marker.read_text() == "cleaned up"


SIGTERM_CLI = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    import sumo_attacks.commands.net_cmd as net_cmd
    def slow(args):
        Path(sys.argv[1]).write_text("started")
        time.sleep(60)
    net_cmd.handle_ring = slow
    from sumo_attacks.cli import main
    sys.exit(main(["net", "ring", "--output", sys.argv[1] + ".net.xml"]))
    """
)


def test_sigterm_stops_any_command_like_ctrl_c(tmp_path):
    marker = tmp_path / "started"
    proc = subprocess.Popen([sys.executable, "-c", SIGTERM_CLI, str(marker)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        while not marker.exists():
            assert proc.poll() is None, proc.stderr.read()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130 and err == "sumo-attacks: interrupted\n"
