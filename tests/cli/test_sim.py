"""``anomap sim`` and ``anomap demo`` end to end: what they write and print, every recording format,
and bad input getting one line and exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tests.cli.helpers import assert_one_line_error, run

QUICK = ["--duration", "0.5", "--scale", "0.25"]


@pytest.mark.parametrize(
    ("fmt", "recording", "stored"),
    [
        ("mcap", "recording", "ros2-mcap"),
        ("ros1", "recording.bag", "ros1"),
        ("folder", "recording", "folder"),
        ("ros2-sqlite3", "recording", "ros2-sqlite3"),
    ],
)
def test_sim_writes_recording_rig_truth_in_every_format(
    fmt: str, recording: str, stored: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    code, text, err = run(
        ["sim", "machine_room", "--format", fmt, *QUICK, "--out", str(out)], capsys
    )
    assert code == 0, err
    assert str(out / recording) in text and str(out / "rig.yaml") in text
    assert (out / recording).exists() and (out / "truth" / "trajectory.tum").is_file()
    assert f"format: {stored}" in (out / "config.resolved.yaml").read_text()
    # anomap info with the rig resolves every sensor
    code, info, err = run(
        ["info", str(out / recording), "--rig", str(out / "rig.yaml"), "--json"], capsys
    )
    assert code == 0, err
    data = json.loads(info)
    assert data["rig"]["problems"] == []
    assert all(s["extrinsics"] for s in data["rig"]["sensors"])


def test_sim_series_and_faults(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "series"
    args = [
        "sim",
        "machine_room",
        "--series",
        "2",
        "--faults",
        "hot_spot",
        *QUICK,
        "--out",
        str(out),
    ]
    code, text, err = run(args, capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == [
        "config.resolved.yaml",
        "inspection_00",
        "inspection_01",
    ]
    assert "faults: hot_spot" in text and "faults: none" in text
    kinds = json.loads((out / "inspection_01" / "truth" / "faults.json").read_text())
    assert [f["kind"] for f in kinds] == ["hot_spot"]


def test_sim_bad_inputs_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "x")
    code, _, err = run(["sim", "kitchen", "--out", out], capsys)
    assert_one_line_error(
        code, err, "unknown scene 'kitchen'; the scenes are: plenum, machine_room"
    )
    code, _, err = run(["sim", "plenum", "--faults", "fire", "--out", out], capsys)
    assert_one_line_error(code, err, "its fault kinds are: displacement_small")
    code, _, err = run(["sim", "plenum", "--format", "zip", "--out", out], capsys)
    assert_one_line_error(code, err, "format: 'zip' is not allowed")
    code, _, err = run(["sim", "plenum", "--scale", "3", "--out", out], capsys)
    assert_one_line_error(code, err, "scale")
    code, _, err = run(["sim", "plenum", "--platform", "boat", "--out", out], capsys)
    assert_one_line_error(code, err, "platform: 'boat' is not allowed")
    existing = tmp_path / "existing"
    existing.mkdir()
    code, _, err = run(["sim", "plenum", "--out", str(existing)], capsys)
    assert_one_line_error(code, err, "exists already; pass --overwrite")
    assert not (tmp_path / "x").exists()
    code, _, err = run(
        ["sim", "machine_room", *QUICK, "--out", str(existing), "--overwrite"], capsys
    )
    assert code == 0, err


def test_demo_simulates_and_prints_the_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    code, text, err = run(["demo", "--out", str(out), "--duration", "1", "--scale", "0.25"], capsys)
    assert code == 0, err
    *_, report, added, serve = text.strip().splitlines()
    assert report == f"report: {out / 'inspect' / 'report.html'}"
    # it ends by adding the inspection to the demo's catalog and saying how to serve it
    db = f"sqlite:///{(out / 'anomap.db').resolve()}"
    assert added.startswith(f"added {out / 'inspect'} as I1 to site demo of {db}")
    assert serve.startswith(f"serve it: anomap serve --db {db}")
    data = json.loads((out / "info.json").read_text())
    assert data["rig"]["problems"] == []
    assert {s["name"] for s in data["rig"]["sensors"]} >= {"lidar", "thermal", "acoustic", "imu"}
    assert (out / "sim" / "truth" / "objects.json").is_file()
    # rerunning replaces the demo's own output
    code, _, err = run(["demo", "--out", str(out), "--duration", "1", "--scale", "0.25"], capsys)
    assert code == 0, err
    # but never a folder it did not write
    foreign = tmp_path / "foreign"
    (foreign / "sim").mkdir(parents=True)
    code, _, err = run(["demo", "--out", str(foreign)], capsys)
    assert_one_line_error(code, err, "is not an anomap sim output")
