"""The CLI end to end: `anomap info` and `anomap rig init` on real bag files, and every bad input
of the foundation issue getting one clear line and exit code 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from tests.cli.conftest import RIG, digest
from tests.cli.helpers import assert_one_line_error, run


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["--version"], capsys)
    assert code == 0
    assert out.startswith("anomap ")


def test_help_is_fast_and_imports_nothing_heavy() -> None:
    code = (
        "import sys; from anomap.cli.main import app; "
        "heavy = [m for m in ('rosbags', 'cv2', 'open3d', 'laspy', 'pye57') if m in sys.modules]; "
        "print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("fmt", ["ros1", "ros2-sqlite3", "ros2-mcap", "folder"])
def test_info_with_rig_resolves_intrinsics_and_extrinsics(
    fmt: str,
    recording_factory: Callable[..., Path],
    rig_file: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    rec = recording_factory(fmt=fmt)
    before = digest(rec)
    code, out, err = run(["info", str(rec), "--rig", str(rig_file), "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    counts = {t["name"]: t["count"] for t in data["topics"]}
    assert counts["/velodyne_points"] == 5
    assert counts["/thermal/image_raw"] == 5
    assert counts["/thermal/camera_info"] == 5
    scan = next(t for t in data["topics"] if t["name"] == "/velodyne_points")
    assert scan["stamps_from_header"]
    assert scan["rate_hz"] == pytest.approx(10.0)
    assert scan["log_delay_s"] == pytest.approx(0.1)
    sensors = {s["name"]: s for s in data["rig"]["sensors"]}
    thermal = sensors["thermal"]
    assert thermal["intrinsics"]["fx"] == pytest.approx(20.0)
    assert thermal["extrinsics"]["translation"] == pytest.approx([0, 0, 0])
    lidar = sensors["lidar"]
    assert lidar["extrinsics"]["translation"] == pytest.approx([0.1, 0.0, 0.5])
    assert data["rig"]["problems"] == []
    assert digest(rec) == before  # the input is never modified


def test_info_human_readable(
    recording_factory: Callable[..., Path], rig_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(["info", str(recording_factory()), "--rig", str(rig_file)], capsys)
    assert code == 0
    assert "/velodyne_points" in out
    assert "PinholeCamera" in out


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["info", str(tmp_path / "nope.bag")], capsys)
    assert_one_line_error(code, err, "does not exist")


def test_unknown_format(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "notes.txt"
    path.write_text("not a bag")
    code, _, err = run(["info", str(path)], capsys)
    assert_one_line_error(code, err, "is not a recording anomap can read")


@pytest.mark.parametrize("fmt", ["ros1", "ros2-sqlite3", "ros2-mcap"])
def test_truncated_bag_is_read_as_far_as_it_goes(
    fmt: str,
    tmp_path: Path,
    recording_factory: Callable[..., Path],
    capsys: pytest.CaptureFixture[str],
) -> None:
    rec = recording_factory(fmt=fmt, frames=40)
    files = [rec] if rec.is_file() else [p for p in rec.iterdir() if p.suffix in (".db3", ".mcap")]
    target = files[0]
    os.truncate(target, int(target.stat().st_size * 0.6))
    code, out, err = run(["info", str(rec), "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    assert data["damage"] is not None
    assert 0 < data["message_count"] < 121
    assert "damaged" in err
    assert "Traceback" not in err


def test_rig_topic_missing(
    recording_factory: Callable[..., Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = tmp_path / "bad_rig.yaml"
    rig.write_text(RIG.replace("/velodyne_points", "/ouster/points"))
    code, _, err = run(["info", str(recording_factory()), "--rig", str(rig)], capsys)
    assert_one_line_error(code, err, "/ouster/points of sensor 'lidar' is not in the recording")
    assert "/velodyne_points" in err  # the hint names the topic of the right type


def test_rig_typo(
    recording_factory: Callable[..., Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = tmp_path / "typo.yaml"
    rig.write_text(RIG.replace("units: centikelvin", "unit: centikelvin"))
    code, _, err = run(["info", str(recording_factory()), "--rig", str(rig)], capsys)
    assert_one_line_error(code, err, "unknown key 'unit'")
    assert "did you mean 'units'?" in err


def test_unknown_encoding(
    recording_factory: Callable[..., Path], rig_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = recording_factory(encoding="yuv422", pixels=np.zeros((12, 32), np.uint8))
    code, _, err = run(["info", str(rec), "--rig", str(rig_file)], capsys)
    assert_one_line_error(code, err, "yuv422")


def test_encoding_that_cannot_carry_the_units(
    recording_factory: Callable[..., Path], rig_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = recording_factory(encoding="32FC1", pixels=np.full((12, 16), 21.5, np.float32))
    code, _, err = run(["info", str(rec), "--rig", str(rig_file)], capsys)
    assert_one_line_error(code, err, "cannot carry thermal in centikelvin")


def test_image_size_differs_from_camera_info(
    recording_factory: Callable[..., Path], rig_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = recording_factory(info_size=(640, 480))
    code, _, err = run(["info", str(rec), "--rig", str(rig_file)], capsys)
    assert_one_line_error(code, err, "images are 16x12 but its intrinsics")


def test_nan_in_thermal_image(
    recording_factory: Callable[..., Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = tmp_path / "celsius.yaml"
    rig.write_text(RIG.replace("units: centikelvin", "units: celsius"))
    pixels = np.full((12, 16), 21.5, np.float32)
    pixels[3, 4] = np.nan
    pixels[5, 6] = np.inf
    rec = recording_factory(encoding="32FC1", pixels=pixels)
    code, _, err = run(["info", str(rec), "--rig", str(rig)], capsys)
    assert_one_line_error(code, err, "2 NaN/inf pixels")


def test_scan_without_finite_points(
    recording_factory: Callable[..., Path], rig_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = recording_factory(scan_points=np.full((50, 3), np.nan))
    code, _, err = run(["info", str(rec), "--rig", str(rig_file)], capsys)
    assert_one_line_error(code, err, "no finite points")


def test_debug_shows_the_traceback(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "anomap.cli.main", "--debug", "info", str(tmp_path / "nope")],
        capture_output=True,
        text=True,
    )
    assert out.returncode != 0
    assert "Traceback" in out.stderr


def test_rig_init_drafts_a_rig_that_resolves(
    recording_factory: Callable[..., Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = recording_factory()
    out_rig = tmp_path / "draft.yaml"
    code, _, err = run(["rig", "init", str(rec), "--out", str(out_rig)], capsys)
    assert code == 0, err
    from anomap.rig.model import load_rig

    rig = load_rig(out_rig)
    kinds = {s.kind for s in rig.sensors.values()}
    assert kinds == {"lidar", "thermal"}
    thermal = next(s for s in rig.sensors.values() if s.kind == "thermal")
    assert thermal.camera_info_topic == "/thermal/camera_info"
    code, _, err = run(["info", str(rec), "--rig", str(out_rig)], capsys)
    assert code == 0, err
    # refuses to overwrite
    code, _, err = run(["rig", "init", str(rec), "--out", str(out_rig)], capsys)
    assert_one_line_error(code, err, "pass --force")


def test_info_on_a_point_cloud_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from anomap.core.pointcloud import PointCloud
    from anomap.io.pointcloud import write_point_cloud

    path = write_point_cloud(
        tmp_path / "c.ply",
        PointCloud(np.zeros((3, 3)), {"temperature_c": np.array([20, 30, 40], np.float32)}),
    )
    code, out, _ = run(["info", str(path), "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert data["points"] == 3
    assert {
        "name": "temperature_c",
        "dtype": "float32",
        "shape": [],
        "min": 20.0,
        "max": 40.0,
    } in data["fields"]
