"""The campaigns and reports layers import what their layer may: read from the source, nothing runs.

- the experiment catalog is pure data: it imports no runner, executor or report;
- reports import, of the campaigns layer, only the catalog and the statistics;
- results (a sweep's outputs) does not import the sweep;
- no library module imports the CLI (sumo_attacks/commands, sumo_attacks/cli).
"""

from __future__ import annotations

import ast
import re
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
        if rel.startswith("commands/") or rel in ("cli.py", "__main__.py"):
            continue  # api.py: the run layer's (it still reads the CLI's option parsers; see the lead's RunConfig)
        bad = [d for d in imports(module) if d.startswith(("sumo_attacks.commands", "sumo_attacks.cli"))]
        if bad:
            offenders.append(f"{rel}: {bad}")
    assert not offenders, offenders


@pytest.mark.parametrize("folder", ["campaigns", "reports"])
def test_no_module_over_400_lines(folder: str):
    long = {m.name: n for m in _modules(folder) if (n := len(m.read_text(encoding="utf-8").splitlines())) > 400}
    assert not long, long


# --------------------------------------------------------------------------- the whole package


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        deps = set()
        for dep in imports(path):
            while dep and dep not in modules:  # `from pkg.mod import name` names the module pkg.mod
                dep = dep.rpartition(".")[0]
            if dep and dep != name and not name.startswith(dep + "."):  # a package's own __init__ is no cycle
                deps.add(dep)
        graph[name] = deps
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_circle_finder_finds_a_circle():
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _circles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle_in_the_package():
    """Module-level and in-function imports alike: no two modules of sumo_attacks reach each other."""
    assert _circles(_graph()) == []


def test_the_readme_layout_table_names_every_folder():
    readme = (PACKAGE.parent / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Layout", 1)[1].split("\n## ", 1)[0]
    named = set(re.findall(r"`((?:sumo_attacks/)?[a-z_]+/(?:[a-z_]+/)?)`", section))
    folders = {f"sumo_attacks/{p.name}/" for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    assert folders <= named, f"folders missing from the README layout table: {sorted(folders - named)}"
    for path in named:
        assert (PACKAGE.parent / path).is_dir(), f"the README layout table names {path}, which does not exist"
