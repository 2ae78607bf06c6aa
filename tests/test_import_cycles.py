"""The import graph of anomap has no cycle (lazy imports inside functions included: a cycle
that only a lazy import keeps from failing at import time is still a cycle), and anomap's own
modules are imported at the top of a file, not inside functions, except where a rule says why."""

from __future__ import annotations

import ast
from pathlib import Path

import anomap

#: A stage module re-exporting names that moved into jobs/ (module ``__getattr__``), for one
#: release; these pairs go with the shims.
SHIM_PAIRS = {("anomap.change.history", "anomap.jobs.history")}

SRC = Path(anomap.__file__).parent


def _cycles(graph: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[set[str]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(component)
    return found


def test_cycles_finds_a_three_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [{"a", "b", "c"}]


def test_the_import_graph_has_no_cycle() -> None:
    import grimp

    built = grimp.build_graph("anomap")
    graph = {
        m: {n for n in built.find_modules_directly_imported_by(m) if (m, n) not in _shim_arrows()}
        for m in built.modules
    }
    assert _cycles(graph) == []


def _shim_arrows() -> set[tuple[str, str]]:
    return {(a, b) for pair in SHIM_PAIRS for a, b in (pair, pair[::-1])}


def _lazy_imports(path: Path) -> list[str]:
    """``anomap`` imports inside functions of ``path``, but not in a module ``__getattr__`` (the
    re-export shims' lazy names)."""
    tree = ast.parse(path.read_text())
    found = []
    for func in ast.walk(tree):
        if not isinstance(func, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        if func.name == "__getattr__" and func in tree.body:
            continue
        for node in ast.walk(func):
            if (isinstance(node, ast.ImportFrom) and (node.module or "").startswith("anomap")) or (
                isinstance(node, ast.Import)
                and any(a.name.startswith("anomap") for a in node.names)
            ):
                found.append(f"{path.relative_to(SRC.parent)}:{node.lineno}")
    return found


def test_own_modules_are_imported_at_the_top() -> None:
    # cli/ imports the job a command runs when the command runs, so `anomap --help` and shell
    # completion stay quick (docs/architecture.md, "cli/")
    lazy = [
        hit
        for path in sorted(SRC.rglob("*.py"))
        if path.parent.name != "cli"
        for hit in _lazy_imports(path)
    ]
    assert lazy == []
