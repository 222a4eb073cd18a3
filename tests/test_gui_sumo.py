"""`--gui`: sumo-gui through traci, on a virtual screen (skipped where xvfb-run is missing)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SHORT = ["--window", "60:65", "--set", "simulation.duration_s=70",
         "--set", "phases.during=[60.0,65.0]", "--set", "phases.post=[65.0,70.0]"]


def _cli() -> list[str]:
    script = Path(sys.executable).with_name("sumo-attacks")
    return [str(script)] if script.exists() else [sys.executable, "-m", "sumo_attacks"]


@pytest.mark.sumo
@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run is not installed (Debian package xvfb): sumo-gui has no screen to open on")
def test_gui_run_gives_the_headless_results(tmp_path):
    gui, headless = tmp_path / "gui", tmp_path / "headless"
    cmd = [*_cli(), "run", "paper-I", "--attack", "ba", *SHORT]
    proc = subprocess.run(["xvfb-run", "-a", *cmd, "--gui", "--out", str(gui)], capture_output=True, text=True,
                          timeout=180, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr[-2000:]
    subprocess.run([*cmd, "--out", str(headless)], check=True, capture_output=True, timeout=120)
    assert (gui / "metrics.csv").read_bytes() == (headless / "metrics.csv").read_bytes()
    assert (gui / "run.json").is_file()


@pytest.mark.sumo
def test_gui_without_a_screen_is_one_line_naming_the_option(tmp_path):
    # sumo-gui exits at once where no X display opens; before, the error blamed the configuration
    # ("SUMO refused it: TraCI server already finished")
    out = tmp_path / "gui"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["DISPLAY"] = ":65001"  # no X server listens there
    proc = subprocess.run([*_cli(), "run", "paper-I", "--attack", "ba", *SHORT, "--gui", "--out", str(out)],
                          capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL, env=env)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sumo-attacks: error: --gui: sumo-gui could not "), lines
    # where the machine has the X11 and OpenGL libraries sumo-gui links it says it found no display; where
    # it lacks them (a bare CI machine) the loader's words are named instead
    assert "unable to open display :65001" in lines[0] or "error while loading shared libraries" in lines[0]
    assert not out.exists()
