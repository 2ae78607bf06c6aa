"""`anomap repeat`: repeated runs of a route in, the spread of each finding out."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tests.cli.helpers import run
from tests.fusion.test_repeat import five_runs

from anomap.io.findings import write_findings


@pytest.fixture
def inspections(tmp_path: Path) -> list[Path]:
    folders = []
    for r, findings in enumerate(five_runs()):
        folder = tmp_path / f"mission_{r + 1}"
        write_findings(folder, {"findings": [f.to_json() for f in findings], "reflections": []})
        folders.append(folder)
    return folders


def test_repeat_prints_a_table_and_writes_json(
    inspections: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "repeat.json"
    code, stdout, err = run(["repeat", *map(str, inspections), "--out", str(out)], capsys)
    assert code == 0, err
    assert "repeatability over 5 runs" in stdout
    assert "thermal maximum per run: 1 1 1 1 1 (5/5 on finding 1)" in stdout
    data = json.loads(out.read_text())
    assert data["runs"] == [str(p) for p in inspections]
    board = data["findings"][0]
    assert board["found"] == 5 and board["modalities"] == ["thermal", "acoustic"]
    assert board["peak"]["thermal"]["std_m"] < 0.1
    assert np.linalg.norm(np.asarray(board["center"]["mean"]) - [3.0, 0.7, 0.6]) < 0.05


def test_repeat_json_on_stdout_and_the_radius(
    inspections: list[Path], capsys: pytest.CaptureFixture[str]
) -> None:
    files = [str(p / "findings.json") for p in inspections]
    code, stdout, err = run(["repeat", *files, "--json", "--radius-m", "0.001"], capsys)
    assert code == 0, err
    data = json.loads(stdout)
    assert data["association_radius_m"] == 0.001
    assert len(data["findings"]) > 3  # 2 cm of jitter no longer associates


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["{tmp}/one"], "at least two runs"),
        (["{tmp}/a", "{tmp}/b"], "does not exist"),
        (["{tmp}/a", "{tmp}/b", "--radius-m", "-1"], "--radius-m must be > 0"),
    ],
)
def test_repeat_refuses_bad_input_with_one_line(
    args: list[str], expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(["repeat", *(a.format(tmp=tmp_path) for a in args)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("anomap: error: ")
    assert expected in lines[0] and "Traceback" not in err
