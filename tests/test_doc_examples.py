"""The files the docs show are files the code takes, and every CLI option says what it does.

The sweep file of docs/sweeps.md and the plan file of docs/porting.md are read as a user would
copy them (the sweep example used to set `delay_s` and `attack` in two tables, which the loader
refuses); nothing is simulated.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _block(doc: str, heading: str, lang: str) -> str:
    text = (ROOT / "docs" / doc).read_text(encoding="utf-8")
    found = re.search(re.escape(heading) + r".*?```" + lang + r"\n(.*?)```", text, re.S)
    assert found, f"no ```{lang} block after {heading!r} in docs/{doc}"
    return found.group(1)


def test_the_sweep_file_of_the_docs_loads(tmp_path):
    from sumo_attacks.campaigns.sweep_file import load_sweep

    path = tmp_path / "example.toml"
    path.write_text(_block("sweeps.md", "## The sweep file", "toml"), encoding="utf-8")
    sweep = load_sweep(path)
    runs = sweep.runs()
    assert len(runs) == 50 * 3 * 2 * 2  # the sample's n crossed with the grid
    assert {r.settings["attack"] for r in runs} <= {"dpda", "ma"}


def test_the_plan_file_of_the_docs_loads(tmp_path):
    from sumo_attacks.run.plan_file import load_plan

    path = tmp_path / "plan.toml"
    path.write_text(_block("porting.md", "## A plan file", "toml"), encoding="utf-8")
    settings = load_plan(path).settings
    assert settings["attack"] == "ba" and settings["hidden"] == 2 and settings["fcd_scope"] == "attacked"


def _subparsers(parser: argparse.ArgumentParser, name: str = "sumo-attacks"):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _subparsers(sub, f"{name} {sub_name}")


@pytest.mark.parametrize("command", [name for name, _ in _subparsers(__import__("sumo_attacks.cli").cli.build_parser())])
def test_every_option_has_a_help_text(command):
    from sumo_attacks.cli import build_parser

    parser = dict(_subparsers(build_parser()))[command]
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        assert action.help and action.help.strip(), f"{command}: {'/'.join(action.option_strings) or action.dest} has no help"
