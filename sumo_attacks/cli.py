"""The `sumo-attacks` command: subcommands, each a thin module under sumo_attacks/commands/.

Bad input exits 2 with one line naming the file (or option) and the field; `--debug` shows the
traceback instead.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import traceback

from sumo_attacks import __version__
from sumo_attacks.core.errors import ConfigError, SumoAttacksError, os_error_text
from sumo_attacks.core.interrupts import sigterm_as_interrupt

PROG = "sumo-attacks"


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (and exit code 2)."""

    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    from sumo_attacks.commands import COMMANDS

    parser = _Parser(prog=PROG, description="Communication-based cyberattacks on ACC vehicles in SUMO.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for command in COMMANDS:
        command.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    own, sumo_args = split_sumo_args(argv)
    debug = "--debug" in own
    if debug:  # anywhere before `--` (after the command too: `run ... --debug`); argparse knows it first only
        argv = ["--debug", *(a for a in own if a != "--debug"), *(["--", *sumo_args] if sumo_args else [])]
    # `kill PID` stops any command as Ctrl-C does: its work folders removed, its children stopped, exit 130
    with _messages_to_stderr(debug), sigterm_as_interrupt():
        return _main(argv, debug)


def _main(argv: list[str], debug: bool) -> int:
    parser = build_parser()
    argv, sumo_args = split_sumo_args(argv)
    try:
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # usage errors (already printed as one line), --help, --version
            return exc.code if isinstance(exc.code, int) else 2
        if sumo_args and not getattr(args, "accepts_sumo_args", False):
            raise ConfigError("--", " ".join(sumo_args), f"options for SUMO after -- are only accepted by `{PROG} run --sumocfg`")
        args.sumo_args = sumo_args
        return int(args.handler(args) or 0)
    except SumoAttacksError as exc:
        if debug:
            traceback.print_exc()
        sys.stderr.write(f"{PROG}: error: {shorten(str(exc))}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write(f"{PROG}: interrupted\n")
        return 130
    except BrokenPipeError:  # e.g. `sumo-attacks sweep ... --dry-run | head`
        sys.stderr.close()
        return 0
    except OSError as exc:  # a path the command cannot create, read or write (an output under a file, a symlink loop)
        if debug:
            traceback.print_exc()
        sys.stderr.write(f"{PROG}: error: {os_error_text(exc)}\n")
        return 2


#: an error line longer than this is cut in the middle (an echoed `--targets ids:` of 10k ids was 60 kB)
MAX_ERROR_CHARS = 1000


def shorten(text: str, limit: int = MAX_ERROR_CHARS) -> str:
    """`text`, or its start and end around a note of what was left out: the problem is said at the end."""
    if len(text) <= limit:
        return text
    head, tail = limit * 3 // 5, limit * 2 // 5
    return f"{text[:head]} [... {len(text) - head - tail} characters left out ...] {text[-tail:]}"


MESSAGE_FORMAT = "%(levelname)s: %(message)s"


class _CurrentStderr(logging.StreamHandler):
    """Writes to sys.stderr as it is when a message is logged (not the one of the first call)."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)
        self.setFormatter(logging.Formatter(MESSAGE_FORMAT))

    @property
    def stream(self):  # type: ignore[override]
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


@contextlib.contextmanager
def _messages_to_stderr(debug: bool):
    """The package's warnings (and with --debug its debug messages) on the current stderr while the
    command runs, whatever the caller's logging holds; logging is left as it was found. With --debug
    the root logger also shows other libraries' messages, if the caller has not configured it."""
    package = logging.getLogger("sumo_attacks")
    root = logging.getLogger()
    handler = _CurrentStderr()
    saved = package.level, package.propagate, root.level
    package.addHandler(handler)
    package.setLevel(logging.DEBUG if debug else logging.WARNING)
    package.propagate = False  # once on stderr, not again through the caller's handlers
    others = None
    if debug and not root.handlers:
        others = _CurrentStderr()
        root.addHandler(others)
        root.setLevel(logging.DEBUG)
    try:
        yield
    finally:
        package.removeHandler(handler)
        package.setLevel(saved[0])
        package.propagate = saved[1]
        if others is not None:
            root.removeHandler(others)
            root.setLevel(saved[2])


def split_sumo_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """Everything after the first bare `--` goes to SUMO unparsed (argparse would take it as positionals)."""
    if "--" in argv:
        i = argv.index("--")
        return argv[:i], argv[i + 1:]
    return argv, []


def fail(option: str, problem: str, value: str = "") -> ConfigError:
    """A ConfigError about a command-line option."""
    return ConfigError(option, value, problem)


if __name__ == "__main__":
    sys.exit(main())
