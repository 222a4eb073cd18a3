"""Parsing of the command-line values that several subcommands share."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_attacks.run.scenario import parse_value
from sumo_attacks.core.errors import ConfigError


def parse_sets(items: list[str] | None) -> dict:
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError("--set", item, "expected KEY=VALUE")
        out[key] = parse_value(value.strip())
    return out


def path_arg(text: str) -> Path:
    """An argparse type for a file or folder path: an empty one is refused (Path('') is the current
    folder, so `--out ''` would publish a run into it)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a path, got {text!r}")
    return Path(text)


def prepare_parent(path: Path, option: str) -> None:
    """The folder an output file goes into, made now: one that cannot be made is this option's error."""
    from sumo_attacks.run.outputs import prepare_out_dir

    try:
        prepare_out_dir(Path(path).parent, option)
    except ConfigError as exc:
        raise ConfigError(option, str(path), f"cannot write there: {exc.field}: {exc.problem}") from None



def add_fcd_options(parser, default_mode: str = "keep") -> None:
    """--fcd keep|gzip|drop and --fcd-format csv|xml (sumo_attacks/run/config.py: FCD_MODES, FCD_FORMATS)."""
    parser.add_argument("--fcd", choices=("keep", "gzip", "drop"), default=None,
                        help=f"what the run folder keeps of the FCD: keep it, keep it gzipped (SUMO writes .gz), or drop it "
                             f"after the metrics are read (default {default_mode})")
    parser.add_argument("--fcd-format", choices=("csv", "xml"), default=None,
                        help="FCD as SUMO's CSV (fcd.csv, read fast; default) or XML (fcd.xml); a platoon scenario always writes fcd.xml")


def fcd_settings(args, default_mode: str | None = None) -> dict:
    """The settings keys --fcd and --fcd-format stand for (absent when not given)."""
    out = {}
    mode = args.fcd if args.fcd is not None else default_mode
    if mode is not None:
        out["fcd"] = mode
    if args.fcd_format is not None:
        out["fcd_format"] = args.fcd_format
    return out
