"""The project's import graph, read from the code (ast): layers that import downward only.

- no cycle among the modules of fmus/ and orchestrator/ (imports anywhere in a file);
- the physics (fmus/) imports no part of orchestrator/;
- the generic core (orchestrator/, outside studies/) does not import the domain layer, except
  the command line registering the domain's subcommands;
- orchestrator/studies/ imports downward through its layers (docs/layout.md), and only its
  command-line module defers imports into functions (it keeps ``vbi --help`` from loading
  numpy, scipy, fmpy and matplotlib).

The checker is also run on a small made-up tree with a cycle and a physics -> orchestrator
import, so that it is seen to find them.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("fmus", "orchestrator")
#: orchestrator/studies/, bottom to top: a module imports only from layers below its own
STUDY_LAYERS = (
    ("catalogue", "impact", "grid"),
    ("road_figures", "traffic_figures", "interfaces"),
    ("systems",),
    ("examples", "cases", "analysis"),
    ("report",),
    ("study",),
    ("commands",),
)


@dataclass(frozen=True)
class Import:
    source: str  # importing module
    target: str  # imported project module
    local: bool  # inside a function


def modules(root: Path, packages: tuple[str, ...]) -> dict[str, Path]:
    """Dotted module name -> file, for every .py file of the packages."""
    found = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


def imports(root: Path, packages: tuple[str, ...]) -> list[Import]:
    """Every import of a project module by a project module (the longest module named)."""
    mods = modules(root, packages)

    def project_module(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    out = []
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]

        def visit(node: ast.AST, local: bool, name: str = name, package: str = package) -> None:
            for child in ast.iter_child_nodes(node):
                inside = local or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
                targets: list[str] = []
                if isinstance(child, ast.Import):
                    targets = [a.name for a in child.names]
                elif isinstance(child, ast.ImportFrom):
                    base = child.module or ""
                    if child.level:
                        up = package.split(".")[: len(package.split(".")) - child.level + 1]
                        base = ".".join(up + ([base] if base else []))
                    targets = [f"{base}.{a.name}" for a in child.names] or [base]
                for target in {project_module(t) for t in targets} - {None, name}:
                    out.append(Import(name, target, inside))
                visit(child, inside)

        visit(ast.parse(path.read_text()), False)
    return out


def cycles(edges: list[Import]) -> set[frozenset[str]]:
    """The groups of modules that import each other, directly or not (parent packages aside)."""
    graph: dict[str, set[str]] = {}
    for e in edges:
        related = e.target.startswith(e.source + ".") or e.source.startswith(e.target + ".")
        if not related:
            graph.setdefault(e.source, set()).add(e.target)

    def reachable(start: str) -> set[str]:
        seen, todo = set(), list(graph.get(start, ()))
        while todo:
            v = todo.pop()
            if v not in seen:
                seen.add(v)
                todo.extend(graph.get(v, ()))
        return seen

    reach = {v: reachable(v) for v in graph}
    return {
        frozenset({v} | {w for w in reach[v] if v in reach.get(w, ())})
        for v in graph
        if v in reach[v]
    }


def physics_to_orchestrator(edges: list[Import]) -> list[Import]:
    return [e for e in edges if e.source.startswith("fmus") and e.target.startswith("orchestrator")]


EDGES = imports(REPO, PACKAGES)


def test_the_project_has_no_import_cycle():
    found = cycles(EDGES)
    assert found == set(), sorted(sorted(c) for c in found)


def test_the_physics_imports_no_part_of_the_orchestrator():
    assert physics_to_orchestrator(EDGES) == []


def test_the_generic_core_does_not_import_the_domain_layer():
    upward = [
        e
        for e in EDGES
        if e.source.startswith("orchestrator.")
        and not e.source.startswith("orchestrator.studies")
        and e.target.startswith("orchestrator.studies")
    ]
    assert [(e.source, e.target) for e in upward] == [
        ("orchestrator.cli", "orchestrator.studies.commands")
    ]


def test_the_domain_layer_imports_downward_and_at_module_level():
    layer = {f"orchestrator.studies.{m}": k for k, names in enumerate(STUDY_LAYERS) for m in names}
    studies = {m for m in modules(REPO, PACKAGES) if m.startswith("orchestrator.studies.")}
    assert studies == set(layer), "every module of orchestrator/studies/ has a layer"
    within = [e for e in EDGES if e.source in layer and e.target in layer]
    assert within, "the domain layer's modules import each other: the check sees them"
    upward = [(e.source, e.target) for e in within if layer[e.target] >= layer[e.source]]
    assert upward == []
    deferred = {e.source for e in EDGES if e.source in layer and e.local}
    assert deferred == {"orchestrator.studies.commands"}


def test_the_checker_finds_a_cycle_and_an_upward_import(tmp_path):
    files = {
        "fmus/__init__.py": "",
        "fmus/car.py": "from fmus import road\n",
        "fmus/road.py": "def f():\n    from . import car\n    from orchestrator.core import x\n",
        "orchestrator/__init__.py": "",
        "orchestrator/core.py": "x = 1\n",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    edges = imports(tmp_path, PACKAGES)
    assert cycles(edges) == {frozenset({"fmus.car", "fmus.road"})}
    assert physics_to_orchestrator(edges) == [Import("fmus.road", "orchestrator.core", True)]
