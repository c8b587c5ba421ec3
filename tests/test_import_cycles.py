"""No import cycle among the modules of ``bivla`` and ``services``, hidden or not.

Static: every ``import`` / ``from ... import`` statement of every module counts, at module level,
inside a function or under ``if TYPE_CHECKING:`` alike (a cycle hidden in a function still marks
a split in the wrong place). A package's ``__init__`` counts as a module of its own:
``from a.b import c`` depends on the submodule ``a.b.c`` when there is one, else on ``a.b``.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("bivla", "services")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {
        _module_name(path): path
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
    }


def _absolute(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def _targets(tree: ast.AST, module: str, is_package: bool, known: set[str]) -> set[str]:
    """The project modules ``tree`` imports (the longest known prefix of each name)."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node, module, is_package)
            # `from pkg import sub` imports the submodule; `from pkg import name`, pkg itself
            names.update(
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                for alias in node.names
            )
    found = set()
    for name in names:
        parts = name.split(".")
        while parts and ".".join(parts) not in known:
            parts.pop()
        if parts:
            found.add(".".join(parts))
    found.discard(module)
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports anywhere in its body."""
    modules = _modules()
    known = set(modules)
    return {
        name: _targets(
            ast.parse(path.read_text(), str(path)), name, path.name == "__init__.py", known
        )
        for name, path in modules.items()
    }


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(cycles)


def test_no_import_cycle() -> None:
    cycles = find_cycles(import_graph())
    assert cycles == [], "import cycles (each line one group of modules):\n" + "\n".join(
        " <-> ".join(group) for group in cycles
    )


def test_no_type_checking_block() -> None:
    """``if TYPE_CHECKING:`` exists only to hide a cycle; none is allowed."""
    offenders = []
    for name, path in _modules().items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                offenders.append(f"{name}:{node.lineno}")
    assert offenders == [], f"`if TYPE_CHECKING:` in {offenders}"


def test_the_checker_sees_hidden_cycles() -> None:
    """The checker itself: a function-level import closes a cycle it must report."""
    source_a = "def f():\n    from pkg import b\n"
    source_b = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.a import X\n"
    known = {"pkg", "pkg.a", "pkg.b"}
    graph = {
        "pkg.a": _targets(ast.parse(source_a), "pkg.a", False, known),
        "pkg.b": _targets(ast.parse(source_b), "pkg.b", False, known),
    }
    assert graph == {"pkg.a": {"pkg.b"}, "pkg.b": {"pkg.a"}}
    assert find_cycles(graph) == [["pkg.a", "pkg.b"]]
    assert find_cycles({"pkg.a": {"pkg.b"}, "pkg.b": set()}) == []


def _package_graph(graph: dict[str, set[str]], depth: int) -> dict[str, set[str]]:
    """The module graph seen at the first ``depth`` name parts (a module deeper than that counts
    as its package there), without self-edges."""

    def cut(name: str) -> str:
        return ".".join(name.split(".")[:depth])

    packages: dict[str, set[str]] = {}
    for module, targets in graph.items():
        edges = packages.setdefault(cut(module), set())
        edges.update(cut(t) for t in targets if cut(t) != cut(module))
    return packages


def _split_services() -> list[str]:
    """The services with subpackages (``services.controller``, ``services.policy``, ...)."""
    return sorted(
        {f"services.{p.parent.parent.name}" for p in ROOT.glob("services/*/*/__init__.py")}
    )


def test_no_cycle_between_a_services_subpackages() -> None:
    """A service's subpackages and top-level modules are layers: none imports one that imports it
    back (checked for every service with subpackages)."""
    graph = import_graph()
    services = _split_services()
    assert {"services.controller", "services.policy", "services.recorder"} <= set(services)
    found = {}
    for service in services:
        inside = {
            name: {t for t in targets if t.startswith(f"{service}.")}
            for name, targets in graph.items()
            if name.startswith(f"{service}.")
        }
        if cycles := find_cycles(_package_graph(inside, 3)):
            found[service] = cycles
    assert found == {}, f"cycles between subpackages: {found}"
