"""Family 4: Ctrl-C (SIGINT) and SIGTERM during a run exit 130 / 143 with one line, leave no
partial file, leave an existing output as it was, and a rerun works."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from tests.hostile.harness import tree_digest

_RUN = "import sys; from anomap.cli.main import main; sys.exit(main(sys.argv[1:]))"


def _start(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    return subprocess.Popen(
        [sys.executable, "-c", _RUN, *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        # a new session: the signal goes to this run only, as a user's Ctrl-C to a foreground job
        start_new_session=True,
    )


def _wait_for_staging(folder: Path, proc: subprocess.Popen[str], timeout_s: float = 120) -> None:
    """Until the run has started writing (its staging folder beside the output exists)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(p.name.startswith(".out.") for p in folder.iterdir()):
            time.sleep(0.3)  # well inside the work, past the imports
            return
        if proc.poll() is not None:
            pytest.fail(f"the run ended before it started writing: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the run never started writing")


@pytest.mark.parametrize(
    ("signum", "code", "word"),
    [
        (signal.SIGINT, 130, "interrupted"),
        (signal.SIGTERM, 143, "stopped by SIGTERM"),
    ],
)
def test_a_signal_during_inspect_leaves_nothing_and_the_old_output_untouched(
    signum: int, code: int, word: str, tmp_path: Path, hostile_places: dict[str, Path]
) -> None:
    sample = hostile_places["sample"]
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.txt").write_text("an earlier inspection's output\n")
    before = tree_digest(out)
    args = [
        "inspect",
        str(sample / "recording"),
        "--rig",
        str(sample / "rig.yaml"),
        "--out",
        str(out),
    ]
    proc = _start(args, tmp_path)
    _wait_for_staging(tmp_path, proc)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines == [f"anomap: error: {word}; nothing was written to {out}"], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"], "a partial output was left"
    assert tree_digest(out) == before

    if signum == signal.SIGINT:  # and a rerun works
        shutil.rmtree(out)
        rerun = _start(args, tmp_path)
        _, err = rerun.communicate(timeout=300)
        assert rerun.returncode == 0, err
        assert (out / "report.html").is_file()
