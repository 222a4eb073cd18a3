"""SUMO's start messages read into one line (sumo/start_messages.py), without SUMO."""

from __future__ import annotations

import os
import subprocess
import sys

from sumo_attacks.sumo.start_messages import refusal

TRUNCATED_NET = """Warning: Column based formats are still experimental.
Error: input ended before all started tags were ended; last tag started is 'net'
 In file '/data/my net.net.xml'
 At line/column 61/3.
Quitting (on error).
"""

UNKNOWN_OPTION = """Error: On processing option '--frobnicate':
 No option with the name 'frobnicate' exists.
Error: The parameter '1' is not allowed in this context.
 Switch or parameter name expected.
"""


def test_the_first_error_names_its_file_and_place():
    got = refusal(TRUNCATED_NET)
    assert got.file == "/data/my net.net.xml" and got.where == "line 61, column 3"
    assert got.problem == "input ended before all started tags were ended; last tag started is 'net'"


def test_continuation_lines_join_the_first_error_only():
    got = refusal(UNKNOWN_OPTION)
    assert (got.file, got.where) == ("", "")
    assert got.problem == "On processing option '--frobnicate': No option with the name 'frobnicate' exists"


def test_warnings_alone_are_no_refusal():
    assert refusal("Warning: Column based formats are still experimental.\n") is None
    assert refusal("") is None


HOLD = """
import os, sys
from sumo_attacks.sumo.start_messages import held_stderr
with held_stderr() as held:
    os.write(2, b"Error: from C\\n")
print(repr(held.text))
os.write(2, b"after\\n")
held.replay()
"""


def test_held_stderr_takes_the_descriptor_and_gives_it_back():
    proc = subprocess.run([sys.executable, "-c", HOLD], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == repr("Error: from C\n")
    assert proc.stderr == "after\nError: from C\n"  # held back while held, replayed when asked


def test_a_failed_start_is_bad_input_when_sumo_says_why():
    from sumo_attacks.core.errors import ConfigError, SimulationError
    from sumo_attacks.sumo.start_messages import start_failure

    args = ["-c", "my.sumocfg", "--end", "5"]
    named = start_failure("Process Error", TRUNCATED_NET, args)  # SUMO's own lines name the file
    assert isinstance(named, ConfigError) and (named.source, named.field) == ("/data/my net.net.xml", "line 61, column 3")
    said = start_failure("The edge 'NOPE' within the route for vehicle 'v' is not known.", "", args)  # libsumo's message
    assert isinstance(said, ConfigError) and said.source == "my.sumocfg" and "The edge 'NOPE'" in said.problem
    for silent in ("Process Error", "Connection closed by SUMO.", ""):  # no word from SUMO: it failed, not the input
        assert isinstance(start_failure(silent, "", args), SimulationError)
    # a sumo process of the traci backend that quit on its input without its Error: line
    quit = start_failure("Connection closed by SUMO.", "Quitting (on error).\n", args)
    assert isinstance(quit, ConfigError) and quit.source == "my.sumocfg" and "--backend libsumo" in quit.problem
    # sumo-gui without a screen: the option is named, not the configuration
    gui = start_failure("TraCI server already finished", "FXApp::openDisplay: unable to open display :0.0\n", args, gui=True)
    assert isinstance(gui, ConfigError) and gui.source == "--gui" and "unable to open display :0.0" in gui.problem
    assert "xvfb-run" in gui.problem
    # sumo-gui on a system without the X11 or OpenGL libraries it links: --gui named too; sumo itself: SUMO failing
    lost = "/venv/sumo/bin/sumo-gui: error while loading shared libraries: libX11.so.6: cannot open shared object file\n"
    gui = start_failure("Connection closed by SUMO.", lost, args, gui=True)
    assert isinstance(gui, ConfigError) and gui.source == "--gui" and "libX11.so.6" in gui.problem
    assert isinstance(start_failure("Connection closed by SUMO.", lost.replace("sumo-gui", "sumo"), args), SimulationError)
