"""SUMO's own messages while it starts, held back and read, so that an input SUMO refuses (a net
file that is not XML, a route on an edge the net lacks, an unknown option after `--`) is one line
naming the file, not SUMO's lines and then ours.

SUMO writes its messages to the process's standard error itself: libsumo from C++ in this process
(past Python's sys.stderr, so the descriptor is redirected while it starts: `held_stderr`), a sumo
process of the traci backend through its own stderr, and a few (a missing net file) to its stdout
(each read by a thread: `StderrRelay`). A start
that succeeds gets them back as SUMO wrote them (its warnings); one that fails is read
(`refusal`): SUMO's first `Error:` message, the file it names (`In file '...'`) and where in it
(`At line/column L/C`).
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator

from sumo_attacks.core.errors import ConfigError, SimulationError

#: what SUMO prints as it gives up on a bad input; a sumo process of the traci backend that refused
#: an option prints only this (its `Error:` line is lost with the connection, measured in SUMO 1.28)
QUIT_ON_ERROR = "Quitting (on error)."
#: what sumo-gui (its FOX toolkit) prints as it exits where no X display can be opened (DISPLAY unset or wrong),
#: and what the loader prints where the system lacks a library it links (X11, OpenGL: not in the wheel)
NO_DISPLAY = "unable to open display"
NO_LIBRARY = "error while loading shared libraries"
MAX_HELD_BYTES = 1 << 20  # [bytes] of SUMO's start messages read back (its warnings are short)
_IN_FILE = re.compile(r"^\s*In file '(.*)'\.?\s*$")
_AT = re.compile(r"^\s*At line/column (\d+)/(\d+)\.?\s*$")


@dataclass(frozen=True)
class Refusal:
    """SUMO's first error while starting: the file it names ('' if none), where in it, the problem."""

    file: str
    where: str
    problem: str


def refusal(text: str) -> Refusal | None:
    """SUMO's first `Error:` message in `text` with its indented continuation lines; None without one."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if not line.startswith("Error: "):
            continue
        problem, file, where = [line[len("Error: "):].strip()], "", ""
        for more in lines[i + 1:]:
            if not more.startswith((" ", "\t")):
                break
            found = _IN_FILE.match(more)
            if found:
                file = found.group(1)
                continue
            found = _AT.match(more)
            if found:
                where = f"line {found.group(1)}, column {found.group(2)}"
                continue
            problem.append(more.strip())
        return Refusal(file, where, " ".join(p for p in problem if p).rstrip("."))
    return None


def start_failure(message: str, said: str, sumo_args: list[str], gui: bool = False) -> Exception:
    """The error of a failed start: SUMO refusing its input (its first `Error:`, which names the file
    and where in it, or libsumo's own message) is bad input, a ConfigError naming the file (the
    configuration when SUMO names none); a start that failed without a word from SUMO (a sumo
    process that died, a port) is a SimulationError. A sumo-gui (gui) that found no display, or not
    the system libraries it links, is a ConfigError naming --gui."""
    refused = refusal(said)  # `message`: the first line of the exception the start raised
    config = config_of(sumo_args)
    if gui and refused is None:  # sumo-gui without a screen or its libraries: not the configuration's fault
        lines = [line.strip() for line in said.splitlines()]
        no_display = next((line for line in lines if NO_DISPLAY in line), None)
        if no_display is not None:
            return ConfigError("--gui", "", f"sumo-gui could not open a display ({no_display}): run without --gui, "
                               "or on a virtual screen (xvfb-run -a sumo-attacks run ... --gui)")
        no_library = next((line for line in lines if NO_LIBRARY in line), None)
        if no_library is not None:
            return ConfigError("--gui", "", f"sumo-gui could not start ({no_library}): it needs the system's X11 and "
                               "OpenGL libraries (Debian: apt install xvfb libgl1); or run without --gui")
    if refused is None and QUIT_ON_ERROR in said:  # SUMO quit on its input, but its message went elsewhere (traci)
        return ConfigError(config or "SUMO", "", f"SUMO refused it without saying why ({QUIT_ON_ERROR!r}); "
                           "--backend libsumo shows SUMO's own message")
    if refused is None and not (message and message != "Process Error" and "connection" not in message.lower()):
        return SimulationError(f"SUMO could not start: {message}")
    if refused is None:
        return ConfigError(config or "SUMO", "", f"SUMO refused it: {message}")
    return ConfigError(refused.file or config or "SUMO", refused.where, f"SUMO refused it: {refused.problem}")


def config_of(sumo_args: list[str]) -> str:
    """The configuration file SUMO's options name (-c), or ''."""
    return next((sumo_args[i + 1] for i, a in enumerate(sumo_args[:-1]) if a in ("-c", "--configuration-file")), "")


#: SUMO's words for a route of the input that cannot be driven, said only when its vehicle departs
ROUTE_REFUSALS = ("has no valid route", "No connection between edge")


def step_failure(said: str, config: str) -> Exception:
    """The error of a failed step: a route of the input SUMO cannot drive is bad input naming the
    configuration (exit 2); anything else is SUMO failing (exit 1)."""
    if any(words in said for words in ROUTE_REFUSALS):
        return ConfigError(config or "SUMO", "", f"SUMO refused it during the run: {said}")
    return SimulationError(f"SUMO failed during a step: {said}")


class Held:
    """What SUMO wrote while it started (`text`), and `replay()` to write it out after all."""

    def __init__(self) -> None:
        self.text = ""

    def replay(self) -> None:
        if self.text:
            _write_stderr(self.text)
            self.text = ""


@contextmanager
def held_stderr() -> Iterator[Held]:
    """This process's standard error descriptor into a temporary file for the block (libsumo's start);
    the text is in the yielded Held afterwards, whether the block raised or not."""
    held = Held()
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no descriptor 2 to redirect: SUMO writes where it would have
        yield held
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield held
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            held.text = tmp.read(MAX_HELD_BYTES).decode("utf-8", "replace")


class StderrRelay(threading.Thread):
    """Reads a sumo process's stderr (or stdout): held while it starts, then passed on (or dropped)
    line by line as it comes."""

    def __init__(self, stream, pass_on: bool = True) -> None:
        super().__init__(daemon=True, name="sumo-output")
        self._stream = stream
        self._pass_on = pass_on  # False: what follows the start is dropped (sumo's stdout, as before)
        self._lock = threading.Lock()
        self._held: list[str] = []
        self._held_bytes = 0
        self._holding = True

    def run(self) -> None:
        for raw in iter(self._stream.readline, b""):
            line = raw.decode("utf-8", "replace")
            with self._lock:
                if self._holding:
                    if self._held_bytes < MAX_HELD_BYTES:
                        self._held.append(line)
                        self._held_bytes += len(raw)
                    continue
            if self._pass_on:
                _write_stderr(line)

    def release(self) -> None:
        """The start succeeded: write what was held, and pass on what follows."""
        with self._lock:
            self._holding = False
            held, self._held = self._held, []
        if held and self._pass_on:
            _write_stderr("".join(held))

    def text(self, timeout_s: float = 5.0) -> str:
        """What was held, once the process has ended (its stream closed) or after timeout_s."""
        self.join(timeout_s)
        with self._lock:
            return "".join(self._held)


def _write_stderr(text: str) -> None:
    data = memoryview(text.encode("utf-8", "replace"))
    try:
        while data:
            data = data[os.write(2, data):]
    except OSError:
        pass
