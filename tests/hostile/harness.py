"""The hostile-input harness: each case is a command line, the exit code it must give, and the
guarantees every failure keeps (docs/guarantees.md):

- one line on stderr (``anomap: error: ...``), no traceback;
- every input byte-for-byte as it was (sha256 of each file before and after);
- nothing left beside the output (the output's parent folder lists the same names after).

A case's command line names its files by placeholders: ``{sample}`` (a short simulated
machine-room inspection as a folder recording: ``{sample}/recording``, ``{sample}/rig.yaml``),
``{tiny}`` (a 5-frame LiDAR + thermal ROS 2 bag, ``{tiny_rig}`` its rig), ``{tmp}`` (the case's
own empty folder) and ``{out}`` (``{tmp}/out``, not made). ``prepare`` may write more inputs into
``{tmp}`` and return more placeholders.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from anomap.cli.main import main

Prepare = Callable[[Path, Mapping[str, Path]], Mapping[str, Path] | None]


@dataclass(frozen=True)
class Case:
    """One hostile command: ``argv`` (with placeholders), the exit ``code`` it must give and a
    ``message`` its one stderr line must hold (case-insensitive)."""

    id: str
    argv: tuple[str, ...]
    code: int = 2
    message: str = ""
    prepare: Prepare | None = None
    #: warnings (``anomap: warning: ...``) may come before the error line
    warnings_ok: bool = False
    #: what stdout must hold, for cases that succeed (code 0)
    stdout: str = ""
    #: extra checks on the case's folder after the run
    check: Callable[[Path], None] | None = field(default=None, compare=False)

    def __str__(self) -> str:
        return self.id


def cases_param(cases: list[Case]) -> pytest.MarkDecorator:
    """``@cases_param(CASES)``: one test per case, named by its id."""
    ids = [c.id for c in cases]
    assert len(set(ids)) == len(ids), "duplicate hostile case ids"
    return pytest.mark.parametrize("case", cases, ids=ids)


def tree_digest(path: Path) -> dict[str, str]:
    """sha256 of every regular file under ``path`` (or of ``path`` itself), by relative name."""
    if path.is_file():
        return {".": _sha256(path)}
    return {
        str(p.relative_to(path)): _sha256(p)
        for p in sorted(path.rglob("*"))
        if p.is_file() and not p.is_symlink()
    }


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _listing(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()} if folder.is_dir() else set()


def run_case(
    case: Case,
    tmp: Path,
    places: Mapping[str, Path],
    capsys: pytest.CaptureFixture[str],
) -> tuple[int, str, str]:
    """Run ``case`` and assert its exit code, its stderr line and the guarantees."""
    env: dict[str, Path] = {**places, "tmp": tmp, "out": tmp / "out"}
    if case.prepare is not None:
        env.update(case.prepare(tmp, env) or {})
    argv = [a.format(**{k: str(v) for k, v in env.items()}) for a in case.argv]
    # inputs: every existing path the case made or was given, named on the command line
    roots = [Path(p).resolve() for p in env.values()]
    inputs = {
        a: tree_digest(Path(a))
        for a in argv
        if a != str(env["out"])
        and not a.startswith("-")
        and _exists(Path(a))
        and any(Path(a).resolve().is_relative_to(r) for r in roots)
        and (Path(a).is_file() or Path(a).is_dir())
    }
    out_parent = env["out"].parent
    listed_before = _listing(out_parent)
    capsys.readouterr()
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == case.code, f"{case.id}: exit {code}, expected {case.code}\n{err}"
    assert "Traceback" not in err, err
    if case.code != 0:
        lines = err.strip().splitlines()
        errors = [line for line in lines if line.startswith("anomap: error: ")]
        others = [line for line in lines if not line.startswith("anomap: error: ")]
        assert len(errors) == 1, f"{case.id}: expected one error line\n{err}"
        if case.warnings_ok:
            assert all(line.startswith("anomap: warning: ") for line in others), err
        else:
            assert not others, f"{case.id}: expected one line on stderr\n{err}"
        assert case.message.lower() in errors[0].lower(), f"{case.id}: {errors[0]}"
        # nothing left beside the output of a failed run
        assert _listing(out_parent) == listed_before, (
            f"{case.id}: left {_listing(out_parent) - listed_before} in {out_parent}"
        )
    else:
        assert case.stdout in out, out
    for path, before in inputs.items():
        if _exists(Path(path)):
            assert tree_digest(Path(path)) == before, f"{case.id}: input {path} was modified"
    if case.check is not None:
        case.check(tmp)
    return code, out, err


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):
        return False


def two_findings_runs(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    """``{run1}``, ``{run2}``: two output folders holding an empty findings.json each, and
    ``{f}``: the second one's file (a ``prepare`` for commands that read findings)."""
    doc = '{"format": "anomap-findings", "version": 1, "findings": []}\n'
    for name in ("run1", "run2"):
        (tmp / name).mkdir()
        (tmp / name / "findings.json").write_text(doc)
    return {"run1": tmp / "run1", "run2": tmp / "run2", "f": tmp / "run2" / "findings.json"}
