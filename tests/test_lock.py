"""requirements.lock is resolved from the dependencies pyproject.toml lists now (its header
carries their digest; `make lock` refreshes both)."""

from __future__ import annotations

import runpy
from pathlib import Path

from tests.conftest import REPO_ROOT


def test_the_lock_is_resolved_from_the_current_dependencies() -> None:
    tool = runpy.run_path(str(REPO_ROOT / "scripts" / "lock_inputs.py"))
    assert tool["lock_digest"]() == tool["inputs_digest"](), "run 'make lock' and commit it"


def test_a_changed_dependency_changes_the_digest(tmp_path: Path) -> None:
    root = tmp_path
    tool = runpy.run_path(str(REPO_ROOT / "scripts" / "lock_inputs.py"))
    text = (REPO_ROOT / "pyproject.toml").read_text()
    (root / "requirements-build.in").write_text((REPO_ROOT / "requirements-build.in").read_text())
    pins = (REPO_ROOT / "lock-constraints.txt").read_text()
    (root / "lock-constraints.txt").write_text(pins)
    (root / "pyproject.toml").write_text(text)
    before = tool["inputs_digest"](root)
    (root / "pyproject.toml").write_text(text.replace('"numpy>=1.26"', '"numpy>=2.0"'))
    assert tool["inputs_digest"](root) != before
    (root / "pyproject.toml").write_text(text)
    # a pin of the lock (torch's CPU build) is an input too; its comments are not
    (root / "lock-constraints.txt").write_text(pins.replace("2.13.0+cpu", "2.14.1+cpu"))
    assert tool["inputs_digest"](root) != before
    (root / "lock-constraints.txt").write_text("# a comment\n" + pins)
    assert tool["inputs_digest"](root) == before
    # a tool setting is not an input of the lock
    (root / "pyproject.toml").write_text(text.replace("line-length = 100", "line-length = 99"))
    assert tool["inputs_digest"](root) == before
