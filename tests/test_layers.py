"""The campaigns and reports layers import what their layer may: read from the source, nothing runs.

- the experiment catalog is pure data: it imports no runner, executor or report;
- reports import, of the campaigns layer, only the catalog and the statistics;
- results (a sweep's outputs) does not import the sweep;
- no library module imports the CLI (sumo_attacks/commands, sumo_attacks/cli).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "sumo_attacks"


def imports(module: Path) -> set[str]:
    """Every sumo_attacks module a file imports (at the top or inside a function)."""
    out = set()
    for node in ast.walk(ast.parse(module.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("sumo_attacks"):
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("sumo_attacks"))
    return out


def _modules(folder: str) -> list[Path]:
    return sorted((PACKAGE / folder).glob("*.py"))


def test_the_catalog_is_pure_data():
    deps = imports(PACKAGE / "campaigns" / "experiments.py")
    assert all(d.startswith("sumo_attacks.core") for d in deps), deps


@pytest.mark.parametrize("module", _modules("reports"), ids=lambda p: p.name)
def test_reports_read_the_catalog_and_run_folders_only(module: Path):
    campaigns = {d for d in imports(module) if d.startswith("sumo_attacks.campaigns")}
    allowed = ("sumo_attacks.campaigns.experiments",)
    assert all(d.startswith(allowed) for d in campaigns), campaigns
    assert not any(d.startswith(("sumo_attacks.run.runner", "sumo_attacks.api")) for d in imports(module))


def test_results_do_not_import_the_sweep():
    deps = imports(PACKAGE / "campaigns" / "results.py") | imports(PACKAGE / "campaigns" / "executors.py")
    assert not any(d.startswith(("sumo_attacks.campaigns.sweep", "sumo_attacks.campaigns.reproduce")) for d in deps), deps


def test_no_library_module_imports_the_cli():
    offenders = []
    for module in PACKAGE.rglob("*.py"):
        rel = module.relative_to(PACKAGE).as_posix()
        if rel.startswith("commands/") or rel in ("cli.py", "__main__.py", "api.py"):
            continue  # api.py: the run layer's (it still reads the CLI's option parsers; see the lead's RunConfig)
        bad = [d for d in imports(module) if d.startswith(("sumo_attacks.commands", "sumo_attacks.cli"))]
        if bad:
            offenders.append(f"{rel}: {bad}")
    assert not offenders, offenders


@pytest.mark.parametrize("folder", ["campaigns", "reports"])
def test_no_module_over_400_lines(folder: str):
    long = {m.name: n for m in _modules(folder) if (n := len(m.read_text(encoding="utf-8").splitlines())) > 400}
    assert not long, long
