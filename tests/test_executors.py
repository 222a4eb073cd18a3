"""The executor every campaign runs on: a run that hangs is killed at its timeout, one that kills
its worker or raises is reported, and the others finish."""

from __future__ import annotations

import logging
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from sumo_attacks.campaigns.executors import LocalExecutor, check_timeout, run_in_child
from sumo_attacks.core.errors import ConfigError


@dataclass(frozen=True)
class Task:
    run_id: str


def work(task: Task) -> str:
    if task.run_id == "hang":
        time.sleep(120)  # a hung SUMO: nothing short of killing the process stops it
    if task.run_id == "crash":
        os._exit(7)  # SUMO dying hard takes its process with it
    if task.run_id == "sigkill" or (task.run_id.startswith("once:") and not Path(task.run_id[5:]).exists()):
        if task.run_id.startswith("once:"):
            Path(task.run_id[5:]).touch()
        os.kill(os.getpid(), signal.SIGKILL)  # killed from outside (the OOM killer, a user)
    if task.run_id == "raise":
        raise ValueError("bad input found late")
    if task.run_id == "oops":  # a run that logs an exception it caught, with an argument that does not pickle
        try:
            1 / 0
        except ZeroDivisionError:
            logging.getLogger("sumo_attacks.run.runner").exception("caught in %s (%s)", task.run_id, lambda: None)
    if task.run_id.startswith("talk"):  # a run that warns (and says more at debug level) while it runs
        for k in range(3):
            logging.getLogger("sumo_attacks.run.sources").warning("%s: warning %d", task.run_id, k)
            logging.getLogger("sumo_attacks.run.sources").debug("%s: debug %d", task.run_id, k)
    return f"{task.run_id} ok in {os.getpid()}"


def failed(task: Task, error: str) -> str:
    return f"{task.run_id} failed: {error}"


def test_a_hung_run_is_killed_at_its_timeout_and_the_others_finish():
    started = time.monotonic()
    results = list(LocalExecutor(2, work, failed, timeout_s=3).map_unordered([Task("hang"), Task("a"), Task("b"), Task("c")]))
    assert time.monotonic() - started < 60
    assert sorted(r.split(" in ")[0] for r in results) == ["a ok", "b ok", "c ok", "hang failed: timeout after 3 s"]


def test_a_crash_or_an_exception_fails_that_run_only():
    results = list(LocalExecutor(2, work, failed, timeout_s=60).map_unordered([Task("crash"), Task("raise"), Task("a"), Task("b")]))
    by_id = {r.split(" ")[0]: r for r in results}
    assert by_id["crash"].startswith("crash failed: WorkerDied") and "exit code 7" in by_id["crash"]
    assert by_id["raise"] == "raise failed: ValueError: bad input found late"
    assert by_id["a"].startswith("a ok") and by_id["b"].startswith("b ok")


def test_a_worker_killed_by_sigkill_is_retried_once_then_reported_with_the_signal(tmp_path):
    once = f"once:{tmp_path / 'killed-once'}"
    results = list(LocalExecutor(2, work, failed, timeout_s=60).map_unordered([Task("sigkill"), Task(once), Task("a")]))
    by_id = {r.split(" ")[0]: r for r in results}
    # killed every time: reported after its second attempt, with the signal as the exit code (-9)
    assert by_id["sigkill"].startswith("sigkill failed: WorkerDied") and "exit code -9" in by_id["sigkill"]
    # killed on its first attempt only: the retry succeeds
    assert by_id[once].startswith(f"{once} ok"), by_id[once]
    assert by_id["a"].startswith("a ok") and len(results) == 3


def test_results_can_queue_more_tasks_and_workers_are_reused():
    def then(result: str):
        rid = result.split(" ")[0]
        return [Task(rid + "+")] if len(rid) < 3 else []

    results = list(LocalExecutor(1, work, failed).map_unordered([Task("a")], then))
    assert [r.split(" ")[0] for r in results] == ["a", "a+", "a++"]
    assert len({r.split(" in ")[1] for r in results}) == 1  # one worker process did all three


def test_timeout_must_be_positive():
    assert check_timeout(0) is None and check_timeout(None) is None and check_timeout(2) == 2.0
    with pytest.raises(ConfigError):
        check_timeout(-1)


@pytest.mark.sumo
def test_a_sweep_run_over_its_timeout_is_a_failed_run(tmp_path: Path):
    from sumo_attacks.campaigns.results import read_run_json
    from sumo_attacks.campaigns.sweep import parse_sweep, run_sweep

    sweep = parse_sweep({"base": {"scenario": "paper-IV", "attack": "dpda", "simulation.duration_s": 1200.0},
                         "grid": {"delay_s": [1.0]}}, "timeout.toml")
    outcome = run_sweep(sweep, tmp_path / "out", workers=1, progress=False, run_timeout_s=0.5)
    assert (outcome.ok, outcome.failed) == (0, 1)
    (folder,) = (tmp_path / "out" / "runs").iterdir()  # the killed worker's temporary folder became it
    data = read_run_json(folder)
    assert data["status"] == "failed" and data["error"] == "timeout after 0.5 s"


def test_the_workers_log_messages_are_logged_here_at_the_levels_set_here(caplog):
    caplog.set_level(logging.WARNING, logger="sumo_attacks")
    tasks = [Task(f"talk{k}") for k in range(4)]
    results = list(LocalExecutor(2, work, failed, timeout_s=60).map_unordered(tasks))
    assert sorted(r.split(" in ")[0] for r in results) == [f"talk{k} ok" for k in range(4)]
    mine = [r for r in caplog.records if r.name == "sumo_attacks.run.sources"]
    assert sorted(r.getMessage() for r in mine) == sorted(f"talk{k}: warning {i}" for k in range(4) for i in range(3))
    assert {r.levelno for r in mine} == {logging.WARNING}  # debug is below the level set here: never made
    for k in range(4):  # each run's messages in the order it logged them
        assert [r.getMessage() for r in mine if r.getMessage().startswith(f"talk{k}:")] == [f"talk{k}: warning {i}" for i in range(3)]


def test_a_child_run_logs_its_debug_messages_here_when_this_process_asks_for_them(caplog):
    caplog.set_level(logging.DEBUG, logger="sumo_attacks")
    assert run_in_child(work, failed, Task("talk"), 60).startswith("talk ok")
    mine = [(r.levelname, r.getMessage()) for r in caplog.records if r.name == "sumo_attacks.run.sources"]
    assert mine == [(level, f"talk: {word} {i}") for i in range(3) for level, word in (("WARNING", "warning"), ("DEBUG", "debug"))]


def test_a_workers_logged_exception_arrives_as_text_with_its_message_formatted(caplog):
    caplog.set_level(logging.WARNING, logger="sumo_attacks")
    assert run_in_child(work, failed, Task("oops"), 60).startswith("oops ok")
    [record] = [r for r in caplog.records if r.name == "sumo_attacks.run.runner"]
    assert record.levelno == logging.ERROR and record.getMessage().startswith("caught in oops (<function work.<locals>.<lambda>")
    assert record.exc_info is None and "ZeroDivisionError: division by zero" in record.exc_text
