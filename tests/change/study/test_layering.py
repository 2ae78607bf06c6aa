"""The rooms' rule for the simulator: only the study (and the sim/demo commands) import it.

docs/architecture.md: ``anomap.sim`` is imported by ``sim/`` itself, ``change/study/`` (the
STF-Inspector protocol reproduction), ``jobs/demo.py`` and the CLI's ``sim`` and ``demo`` commands;
the product (inspect, map, labeling, change, io, ...) reads what the simulator wrote through io.
Every import counts, at module level or inside a function.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import anomap

SRC = Path(anomap.__file__).parent

#: Modules (paths relative to src/anomap) and packages (ending in "/") that may import anomap.sim.
SIM_ALLOWED = ("sim/", "change/study/", "jobs/demo.py", "cli/sim.py", "cli/demo.py")

#: ... and anomap.change.study: the study itself, the ``anomap change`` job (jobs/change.py), and
#: the one-release shims at the old paths.
STUDY_ALLOWED = (
    "change/study/",
    "jobs/change.py",
    "change/dataset.py",
    "change/evaluate.py",
    "change/simdata.py",
)


def _module_name(path: Path) -> str:
    parts = ("anomap", *path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(source: str, name: str, *, is_package: bool = False) -> Iterator[tuple[int, str]]:
    """(line, absolute module name) of every import in module ``name``'s source, relative ones
    resolved; ``from X import Y`` yields both ``X`` and ``X.Y`` (Y may be a submodule)."""
    package = name if is_package else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            yield node.lineno, module
            for alias in node.names:
                yield node.lineno, f"{module}.{alias.name}"


def _imports_of(path: Path) -> Iterator[tuple[int, str]]:
    return _imported(path.read_text(), _module_name(path), is_package=path.name == "__init__.py")


def _offenders(target: str, allowed: tuple[str, ...]) -> list[str]:
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if any(rel.startswith(a) if a.endswith("/") else rel == a for a in allowed):
            continue
        for line, module in _imports_of(path):
            where = f"anomap/{rel}:{line}"
            if (module == target or module.startswith(target + ".")) and not any(
                f.startswith(where + " ") for f in found
            ):
                found.append(f"{where} imports {module}")
    return found


def test_the_walk_sees_the_allowed_imports() -> None:
    # the check is not vacuous: it finds the imports it allows
    modules = {m for _, m in _imports_of(SRC / "change" / "study" / "simdata.py")}
    assert "anomap.sim.simulate" in modules  # inside a function
    assert any(m.startswith("anomap.change.study") for _, m in _imports_of(SRC / "jobs/change.py"))


def test_every_spelling_of_an_import_is_seen() -> None:
    source = (
        "import anomap.sim.truth\n"
        "from anomap import sim\n"
        "def f():\n"
        "    from ..sim.simulate import simulate\n"
        "    from .. import sim\n"
    )
    found = [m for _, m in _imported(source, "anomap.change.capture")]
    assert "anomap.sim.truth" in found
    assert found.count("anomap.sim") == 2  # from anomap import sim; from .. import sim
    assert "anomap.sim.simulate" in found
    # in anomap/change/__init__.py, "." is anomap.change itself and ".." is anomap
    found = [m for _, m in _imported(source, "anomap.change", is_package=True)]
    assert "anomap.sim.simulate" in found


def test_only_the_study_and_the_sim_commands_import_the_simulator() -> None:
    assert _offenders("anomap.sim", SIM_ALLOWED) == []


def test_the_product_does_not_import_the_study() -> None:
    assert _offenders("anomap.change.study", STUDY_ALLOWED) == []


def test_the_old_paths_still_import_for_one_release() -> None:
    import importlib

    for name in ("dataset", "evaluate", "simdata"):
        shim = importlib.import_module(f"anomap.change.{name}")
        moved = importlib.import_module(f"anomap.change.study.{name}")
        assert shim.__all__
        for public in shim.__all__:
            assert getattr(shim, public) is getattr(moved, public), (name, public)
