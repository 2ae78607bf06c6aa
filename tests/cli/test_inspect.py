"""``anomap inspect`` on the command line: what it writes and prints, and bad input getting one
line and exit code 2 (the machine room's findings are checked in tests/jobs/test_inspect.py)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from tests.cli.helpers import assert_one_line_error, run


@pytest.fixture(scope="module")
def quick_sim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from anomap.sim.simulate import SimConfig, simulate

    out = tmp_path_factory.mktemp("inspect_cli") / "sim"
    simulate(SimConfig(scene="machine_room", duration_s=4.0, scale=0.25), out)
    return out


@pytest.mark.slow
def test_inspect_writes_every_output_and_prints_the_report(
    quick_sim: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    args = ["inspect", str(quick_sim / "recording"), "--rig", str(quick_sim / "rig.yaml")]
    code, text, err = run([*args, "--out", str(out)], capsys)
    assert code == 0, err
    assert text.strip().splitlines()[-1] == f"report: {out / 'report.html'}"
    for name in (
        "trajectory.tum",
        "map.ply",
        "findings.json",
        "findings.csv",
        "report.html",
        "quality.json",
        "config.resolved.yaml",
    ):
        assert (out / name).is_file(), name
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left
    # the resolved config runs again, to the same findings
    again = tmp_path / "again"
    code, _, err = run(
        [*args, "--out", str(again), "--config", str(out / "config.resolved.yaml")], capsys
    )
    assert code == 0, err
    first, second = (json.loads((d / "findings.json").read_text()) for d in (out, again))

    def key(doc: dict[str, Any]) -> list[tuple[Any, ...]]:
        return [
            (f["id"], f["level"], f["modalities"], [round(x, 6) for x in f["center"]])
            for f in doc["findings"]
        ]

    assert key(first) == key(second)


def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = tmp_path / "rig.yaml"
    rig.write_text("sensors:\n  lidar: {kind: lidar, topic: /points}\n")
    code, _, err = run(
        ["inspect", str(tmp_path / "missing"), "--rig", str(rig), "--out", str(tmp_path / "o")],
        capsys,
    )
    assert_one_line_error(code, err, "missing")
    afile = tmp_path / "file"
    afile.write_text("x")
    rec = tmp_path / "rec"
    rec.mkdir()
    code, _, err = run(["inspect", str(rec), "--rig", str(rig), "--out", str(afile)], capsys)
    assert_one_line_error(code, err, "is not a folder")
    bad = tmp_path / "bad.yaml"
    bad.write_text("fusion: {alarms: {thermal_alarm_c: -5}}\n")
    code, _, err = run(
        [
            "inspect",
            str(rec),
            "--rig",
            str(rig),
            "--out",
            str(tmp_path / "o"),
            "--config",
            str(bad),
        ],
        capsys,
    )
    assert_one_line_error(code, err, "thermal_alarm_c")
