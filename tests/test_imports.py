"""The package's floor plan: no import circles, and no module builds on a command module.

Read from the source with ast, function-level imports included (a lazy import is still a
dependency), so the check holds without importing anything.
"""

from __future__ import annotations

import ast
from pathlib import Path

import hypcli

ROOT = Path(hypcli.__file__).resolve().parent

COMMANDS = {"hypcli.__main__", "hypcli.cli", "hypcli.classifiers.commands", "hypcli.options.train",
            "hypcli.experiments.sweep.driver", "hypcli.experiments.reporting.report",
            "hypcli.experiments.stages.montezuma.commands"}
"""Command modules: each is the entry of `hyp` commands and holds nothing another stage builds on
(`hypcli.options.train` is the train-options stage; the options themselves live beside it)."""

RUNNERS = {"hypcli.__main__", "hypcli.cli", "hypcli.experiments.stages.table"}
"""The modules that run commands, and so may import command modules: the command line and the
sweep's table of stage types. (The Montezuma commands run their cells through the sweep's
engine, `hypcli.experiments.sweep.experiment`, which is no command.)"""


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package modules that `name` imports anywhere in its source; `from a import b` counts
    as importing module `a.b` where that is a module, else `a`."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:
                full = f"{base}.{alias.name}"
                found.add(full if full in modules else base)
    return {m for m in found if m in modules and m != name}


def import_graph() -> dict[str, set[str]]:
    modules = package_modules()
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_graph_sees_lazy_and_relative_imports(tmp_path: Path) -> None:
    """The reader finds an import inside a function and a relative one, or the checks are blind."""
    a = tmp_path / "a.py"
    a.write_text("def f():\n    from .b import g\n    import hypcli.errors\n")
    modules = {"pkg.a": a, "pkg.b": tmp_path / "b.py", "hypcli.errors": ROOT / "errors.py"}
    assert imports_of("pkg.a", a, modules) == {"pkg.b", "hypcli.errors"}
    assert circles({"x": {"y"}, "y": {"z"}, "z": {"x"}, "w": {"x"}}) == [["x", "y", "z"]]


def test_no_import_circles() -> None:
    assert circles(import_graph()) == []


def test_only_runners_import_command_modules() -> None:
    graph = import_graph()
    assert COMMANDS <= set(graph), f"command modules not found: {sorted(COMMANDS - set(graph))}"
    offenders = {f"{name} imports {sorted(deps & COMMANDS)}" for name, deps in graph.items()
                 if name not in RUNNERS and deps & COMMANDS}
    assert offenders == set()
