"""The `sumo-attacks` command: subcommands, each a thin module under sumo_attacks/commands/.

Bad input exits 2 with one line naming the file (or option) and the field; `--debug` shows the
traceback instead.
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback

from sumo_attacks import __version__
from sumo_attacks.core.errors import ConfigError, SumoAttacksError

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
    debug = "--debug" in argv
    logging.basicConfig(level=logging.DEBUG if debug else logging.WARNING, format="%(levelname)s: %(message)s")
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
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write(f"{PROG}: interrupted\n")
        return 130
    except BrokenPipeError:  # e.g. `sumo-attacks sweep ... --dry-run | head`
        sys.stderr.close()
        return 0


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
