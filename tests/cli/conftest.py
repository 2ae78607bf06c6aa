"""Small rig recordings for the CLI tests, written with anomap's own writers."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from anomap.core.pointcloud import PointCloud
from anomap.core.records import (
    CameraInfoRecord,
    ImageRecord,
    ScanRecord,
    TransformRecord,
    TransformsRecord,
)

RIG = """\
base_frame: base_link
sensors:
  lidar:   {kind: lidar, topic: /velodyne_points}
  thermal: {kind: thermal, topic: /thermal/image_raw, camera_info_topic: /thermal/camera_info, units: centikelvin}
"""


def camera_info(stamp_ns: int, width: int = 16, height: int = 12) -> CameraInfoRecord:
    K = np.array([[20.0, 0, width / 2], [0, 20.0, height / 2], [0, 0, 1]])
    P = np.hstack([K, np.zeros((3, 1))])
    return CameraInfoRecord(
        stamp_ns, "thermal_optical", width, height, "plumb_bob", np.zeros(5), K, np.eye(3), P
    )


def make_recording(
    path: Path,
    *,
    fmt: str = "ros2-sqlite3",
    encoding: str = "16UC1",
    pixels: np.ndarray | None = None,
    info_size: tuple[int, int] = (16, 12),
    scan_points: np.ndarray | None = None,
    frames: int = 5,
) -> Path:
    """A LiDAR + thermal rig: /tf_static, CameraInfo, 16UC1 centikelvin thermal, scans."""
    from anomap.io.recording.writer import open_writer

    if pixels is None:
        pixels = np.full((12, 16), 29315, dtype=np.uint16)
    if scan_points is None:
        scan_points = np.random.default_rng(0).normal(size=(100, 3)) + np.array([5.0, 0, 0])
    with open_writer(path, format=fmt) as w:  # type: ignore[arg-type]
        w.add_topic("/tf_static", "tf2_msgs/msg/TFMessage", latched=True)
        w.add_topic("/velodyne_points", "sensor_msgs/msg/PointCloud2", layout="velodyne")
        w.add_topic("/thermal/image_raw", "sensor_msgs/msg/Image")
        w.add_topic("/thermal/camera_info", "sensor_msgs/msg/CameraInfo")
        t0 = 1_700_000_000_000_000_000
        T_lidar = np.eye(4)
        T_lidar[:3, 3] = [0.1, 0.0, 0.5]
        T_cam = np.eye(4)
        T_cam[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]
        w.write(
            "/tf_static",
            TransformsRecord(
                t0,
                (
                    TransformRecord(t0, "base_link", "velodyne", T_lidar, static=True),
                    TransformRecord(t0, "base_link", "thermal_optical", T_cam, static=True),
                ),
            ),
        )
        for i in range(frames):
            stamp = t0 + i * 100_000_000
            n = len(scan_points)
            cloud = PointCloud(
                scan_points,
                {
                    "intensity": np.ones(n, np.float32),
                    "ring": np.zeros(n, np.uint16),
                    "time": np.linspace(0, 0.1, n, dtype=np.float32),
                },
            )
            w.write(
                "/velodyne_points", ScanRecord(stamp, "velodyne", cloud), log_ns=stamp + 100_000_000
            )
            w.write(
                "/thermal/image_raw",
                ImageRecord(stamp, "thermal_optical", encoding, pixels),
                log_ns=stamp + 20_000_000,
            )
            w.write(
                "/thermal/camera_info", camera_info(stamp, *info_size), log_ns=stamp + 20_000_000
            )
    return path


def digest(path: Path) -> str:
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
        h.update(str(f.stat().st_mtime_ns).encode())
    return h.hexdigest()


@pytest.fixture
def rig_file(tmp_path: Path) -> Path:
    path = tmp_path / "rig.yaml"
    path.write_text(RIG)
    return path


@pytest.fixture
def recording_factory(tmp_path: Path) -> Callable[..., Path]:
    counter = iter(range(1000))

    def factory(**kwargs: object) -> Path:
        fmt = str(kwargs.get("fmt", "ros2-sqlite3"))
        name = f"rec{next(counter)}" + (".bag" if fmt == "ros1" else "")
        return make_recording(tmp_path / name, **kwargs)  # type: ignore[arg-type]

    return factory
