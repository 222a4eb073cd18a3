"""A run killed mid-way (SIGKILL) leaves no output that looks complete, and does not spoil the
finished run already in the same folder.

Two ways of killing: from outside at a moment while SUMO steps (`sumo-attacks run` as a
subprocess, SIGKILL to its process group), and from inside at each step that publishes (a
wrapper kills its own process just before the k-th rename of a file or folder under the out
folder, and just before and just after the folder swap), so every point of the publication
sequence is hit deterministically. The wrapper runs the run in its own process (the CLI runs it
in a child process, sumo_attacks/run/isolation.py; tests/test_isolation_sumo.py kills that one).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.sumo

ROOT = Path(__file__).resolve().parents[1]
PREVIOUS = ["run", "paper-IV"]  # the baseline, 120 s
SHORT = ["run", "paper-IV", "--attack", "dpda", "--set", "delay_s=6",
         "--set", "simulation.duration_s=100", "--set", "phases.post=[90.0, 100.0]"]
LONG = ["run", "paper-IV", "--attack", "dpda", "--set", "delay_s=6", "--set", "simulation.duration_s=3000"]
RESULT_FILES = ("fcd.csv", "collisions.csv", "metrics.csv", "run.json")

KILL_AT_RENAME = textwrap.dedent(
    """
    import os, signal, sys
    from pathlib import Path
    out, k = Path(sys.argv[1]).resolve(), int(sys.argv[2])
    count = 0
    def step():
        global count
        count += 1
        if count == k:
            os.kill(os.getpid(), signal.SIGKILL)
    def under_out(*paths):
        return any(out == Path(p).resolve() or out in Path(p).resolve().parents for p in paths)
    def counted(real):
        def rename(src, dst, *args, **kwargs):
            if under_out(src, dst):
                step()
            return real(src, dst, *args, **kwargs)
        return rename
    os.replace, os.rename = counted(os.replace), counted(os.rename)
    import sumo_attacks.run.isolation as isolation, sumo_attacks.run.publish as publish, sumo_attacks.run.runner as runner
    isolation.run_isolated = runner.run  # the run in this process, so that this process is the one killed
    real_exchange = publish.exchange_folders
    def exchange(a, b):
        step()  # just before the swap ...
        swapped = real_exchange(a, b)
        step()  # ... and just after it, before the previous contents are removed
        return swapped
    publish.exchange_folders = exchange
    from sumo_attacks.cli import main
    code = main(sys.argv[3:])
    sys.stderr.write(f"publishing-steps={count}\\n")
    sys.exit(code)
    """
)


def _cli(argv: list[str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sumo_attacks", *argv], cwd=ROOT, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True, **kwargs)


def _finished_run(argv: list[str], out: Path) -> dict[str, bytes]:
    proc = _cli([*argv, "--out", str(out)])
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    return _results(out)


def _results(folder: Path) -> dict[str, bytes]:
    """The visible files of an out folder (temporaries start with a dot)."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and not p.name.startswith(".")}


@pytest.fixture(scope="module")
def references(tmp_path_factory) -> dict[str, dict[str, bytes]]:
    base = tmp_path_factory.mktemp("atomic-ref")
    refs = {"previous": _finished_run(PREVIOUS, base / "previous"), "short": _finished_run(SHORT, base / "short")}
    assert refs["previous"]["metrics.csv"] != refs["short"]["metrics.csv"]  # the two runs are distinguishable
    return refs


_COMMENT = re.compile(rb"<!--.*?-->", re.S)


def _same(name: str, a: bytes | None, b: bytes | None) -> bool:
    """Equal contents; fcd.xml up to SUMO's header comment (it names the date and the paths)."""
    if a is None or b is None:
        return a is b
    if name == "fcd.csv":
        return _COMMENT.sub(b"", a) == _COMMENT.sub(b"", b)
    return a == b


def _assert_nothing_new_looks_complete(out: Path, previous: dict[str, bytes], new: dict[str, bytes] | None) -> None:
    """run.json only beside the files of its own run; every visible file is whole (old or new)."""
    now = _results(out)
    if "run.json" in now:
        same_as = previous if now["run.json"] == previous.get("run.json") else None
        assert same_as is not None, "a run.json that belongs to no finished run"
        for name in RESULT_FILES:
            assert now.get(name) == same_as[name], f"run.json of the previous run beside another {name}"
    for name in ("metrics.csv", "collisions.csv", "fcd.csv"):
        if name in now:
            whole = [previous.get(name)] + ([new.get(name)] if new else [])
            if new is None and name == "fcd.csv":
                continue  # an unfinished long run has no reference; its fcd.xml must not be visible (below)
            assert any(_same(name, now[name], w) for w in whole), f"{name} is neither the previous run's nor the new run's (truncated?)"


def _wait_until_stepping(out: Path, proc: subprocess.Popen, min_bytes: int, timeout_s: float = 60.0) -> None:
    """Wait until SUMO has written min_bytes of FCD into the run's temporary folder."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        sizes = [f.stat().st_size for f in out.glob(".run-*/fcd.csv")]
        if sizes and max(sizes) >= min_bytes:
            return
        time.sleep(0.05)
    raise AssertionError("the run never started stepping")


@pytest.mark.parametrize("backend,min_bytes", [("libsumo", 200_000), ("libsumo", 3_000_000), ("traci", 500_000)])
def test_sigkill_while_stepping_keeps_the_previous_run(references, tmp_path, backend, min_bytes):
    out = tmp_path / "out"
    _finished_run(PREVIOUS, out)
    previous = _results(out)
    for name in ("metrics.csv", "collisions.csv", "fcd.csv"):
        assert _same(name, previous[name], references["previous"][name])
    proc = _cli([*LONG, "--backend", backend, "--out", str(out)])
    try:
        _wait_until_stepping(out, proc, min_bytes)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    # the previous finished run is there, byte for byte, and nothing of the killed run is visible
    assert _results(out) == previous
    _assert_nothing_new_looks_complete(out, previous, None)


def test_sigkill_in_an_empty_folder_leaves_no_result(tmp_path):
    out = tmp_path / "fresh"
    proc = _cli([*LONG, "--out", str(out)])
    try:
        _wait_until_stepping(out, proc, 200_000)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)
    assert _results(out) == {}
    # only the hidden temporary folder remains; a later run into the same folder still works
    assert all(p.name.startswith(".") for p in out.iterdir())
    proc = _cli([*SHORT, "--out", str(out)])
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert set(RESULT_FILES) <= set(_results(out))


def _kill_at_rename(k: int, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", KILL_AT_RENAME, str(out), str(k), *SHORT, "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)


def _is_run(now: dict[str, bytes], run: dict[str, bytes]) -> bool:
    """`now` is exactly the files of `run` (fcd.xml up to SUMO's header comment; run.json and
    sumo.log name paths and times)."""
    return set(now) == set(run) and all(_same(n, now[n], run[n]) for n in run if n not in ("run.json", "sumo.log"))


def test_sigkill_at_every_publishing_step(references, tmp_path):
    """Killed before each rename under the out folder and around the folder swap: the folder holds
    the previous complete run or the new complete run, never a mix and never neither."""
    counting = tmp_path / "count"
    done = _kill_at_rename(0, counting)
    assert done.returncode == 0, done.stderr
    steps = int(done.stderr.strip().splitlines()[-1].split("=")[1])
    assert steps >= len(RESULT_FILES) + 2  # each result is written by a rename, then the swap (before, after)
    for name in ("metrics.csv", "collisions.csv", "fcd.csv"):
        assert _same(name, _results(counting)[name], references["short"][name])
    outcomes = []
    for k in range(1, steps + 1):
        out = tmp_path / f"k{k}"
        _finished_run(PREVIOUS, out)
        previous = _results(out)
        killed = _kill_at_rename(k, out)
        assert killed.returncode == -signal.SIGKILL, (k, killed.stderr)
        now = _results(out)
        if now == previous:
            outcomes.append("previous")
        else:
            assert _is_run(now, references["short"]), (k, sorted(now))
            outcomes.append("new")
        shutil.rmtree(out)
    # the swap is the one moment the folder changes: before it the previous run, after it the new one
    assert outcomes == ["previous"] * (steps - 1) + ["new"], outcomes


def test_previous_run_survives_a_kill_while_publishing(tmp_path):
    out = tmp_path / "out"
    _finished_run(PREVIOUS, out)
    previous = _results(out)
    killed = _kill_at_rename(1, out)
    assert killed.returncode == -signal.SIGKILL
    assert _results(out) == previous


# --------------------------------------------------------------------------- sweeps

SWEEP_TOML = """
[base]
scenario = "paper-IV"
attack = "dpda"
simulation.duration_s = 200.0

[grid]
delay_s = [4.0, 6.0, 8.0]

[output]
fcd = "drop"
"""


def _descendants(pid: int) -> list[int]:
    """Every process below pid (ours: the sweep's forkserver and its workers), from /proc."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def _sweep(study: Path, out: Path, *extra: str) -> subprocess.Popen:
    return _cli(["sweep", str(study), "--out", str(out), "--workers", "1", "--no-progress", *extra])


def _finished_runs(out: Path) -> dict[str, dict[str, bytes]]:
    runs = out / "runs"
    if not runs.is_dir():
        return {}
    return {p.name: _results(p) for p in sorted(runs.iterdir()) if p.is_dir() and not p.name.startswith(".")}


def _assert_every_visible_run_is_finished(out: Path) -> None:
    for name, files in _finished_runs(out).items():
        assert "run.json" in files, f"{name} is visible without run.json"
        record = json.loads(files["run.json"])
        assert record["status"] == "ok", name
        metrics = files["metrics.csv"].decode().splitlines()
        assert metrics[0].startswith("phase,") and len(metrics) == 4, name  # header + pre, during, post
        assert files["collisions.csv"].startswith(b"time_s,collider,victim,kind\n")


@pytest.fixture(scope="module")
def sweep_reference(tmp_path_factory):
    import sumo_attacks.campaigns.sweep  # noqa: F401 - a missing sweep module fails, it is not skipped
    base = tmp_path_factory.mktemp("sweep-ref")
    study = base / "study.toml"
    study.write_text(SWEEP_TOML, encoding="utf-8")
    proc = _sweep(study, base / "out")
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    runs = _finished_runs(base / "out")
    assert len(runs) == 3
    return study, runs


def _wait_for(predicate, proc: subprocess.Popen, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    raise AssertionError("timed out waiting for the sweep")


def test_sigkill_of_a_sweep_leaves_only_finished_runs_and_resume_completes_it(sweep_reference, tmp_path):
    study, reference = sweep_reference
    out = tmp_path / "out"
    proc = _sweep(study, out)
    try:
        # one run finished and the next one under way in its hidden .part folder
        _wait_for(lambda: len(_finished_runs(out)) >= 1 and any((out / "runs").glob(".*.part-*")), proc)
        time.sleep(0.3)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    done = _finished_runs(out)
    assert 1 <= len(done) < 3
    _assert_every_visible_run_is_finished(out)
    for name, files in done.items():
        assert files["metrics.csv"] == reference[name]["metrics.csv"]
    before = {name: files["run.json"] for name, files in done.items()}

    resumed = _sweep(study, out, "--resume")
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    after = _finished_runs(out)
    assert sorted(after) == sorted(reference)
    _assert_every_visible_run_is_finished(out)
    for name in before:
        assert after[name]["run.json"] == before[name]  # a finished run is never touched again
    for name in reference:
        for file in ("metrics.csv", "collisions.csv"):
            assert after[name][file] == reference[name][file], (name, file)
    assert not list((out / "runs").glob(".*.part-*"))  # leftovers of the killed run are gone


def test_sigkill_of_one_sweep_worker_is_isolated(sweep_reference, tmp_path):
    """A worker dies mid-run (as if SUMO crashed the process): the sweep goes on, the run is retried."""
    study, reference = sweep_reference
    out = tmp_path / "out"
    proc = _sweep(study, out)
    try:
        _wait_for(lambda: len(_finished_runs(out)) >= 1 and any((out / "runs").glob(".*.part-*")), proc)
        finished_before = _finished_runs(out)
        # the worker ran the finished run (one worker) and is now inside the next one
        (victim,) = {json.loads(f["run.json"])["sweep"]["worker_pid"] for f in finished_before.values()}
        assert victim in _descendants(proc.pid)
        os.kill(victim, signal.SIGKILL)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate(timeout=30)
    assert proc.returncode in (0, 1), err
    assert "Traceback" not in err
    _assert_every_visible_run_is_finished(out)
    runs = _finished_runs(out)
    assert sorted(runs) == sorted(reference)
    for name in reference:
        assert runs[name]["metrics.csv"] == reference[name]["metrics.csv"], name
    later = [n for n in runs if n not in finished_before]
    assert later and all(json.loads(runs[n]["run.json"])["sweep"]["worker_pid"] != victim for n in later)
    # the dead worker's hidden .part folder may stay behind; --resume removes it and reruns nothing
    resumed = _sweep(study, out, "--resume")
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    assert not list((out / "runs").glob(".*.part-*"))
    assert {n: f["run.json"] for n, f in _finished_runs(out).items()} == {n: f["run.json"] for n, f in runs.items()}
