"""How the CLI tests run a command and check a bad-input error (one line, exit code 2)."""

from __future__ import annotations

import pytest

from anomap.cli.main import main


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Run ``anomap ARGS`` in-process: (exit code, stdout, stderr)."""
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, expected: str) -> None:
    """Exit code 2, one ``anomap: error:`` line holding ``expected``, no traceback."""
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("anomap: error: ")
    assert expected in lines[0]
    assert "Traceback" not in err
