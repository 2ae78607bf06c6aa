"""``anomap map`` end to end on the sample recording: outputs, poses from the recording, a
lost odometry stopping with a clear error and leaving the output folder as it was."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from anomap.cli.main import main
from anomap.core.trajectory import Trajectory
from anomap.io.pointcloud import read_point_cloud
from anomap.io.recording import open_recording
from anomap.io.trajectory import read_tum, write_tum
from anomap.mapping.config import MapJobConfig
from anomap.sim.sample import SAMPLE_RIG, START_NS, sample_T_odom_base, write_sample_recording


@pytest.fixture(scope="module")
def sample(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """3 s of the sample rig (ROS 2 bag), its rig file and the ground truth."""
    root = tmp_path_factory.mktemp("map_job")
    recording = write_sample_recording(root / "recording", duration_s=3.0, seed=3)
    rig = root / "rig.yaml"
    rig.write_text(yaml.safe_dump(SAMPLE_RIG))
    stamps = START_NS + np.arange(0, 4_100_000_000, 20_000_000, dtype=np.int64)
    truth = root / "truth.tum"
    write_tum(truth, Trajectory(stamps, sample_T_odom_base((stamps - START_NS) / 1e9), "odom"))
    return {"root": root, "recording": recording, "rig": rig, "truth": truth}


def test_map_writes_trajectory_map_quality_and_config(
    sample: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    out = sample["root"] / "out"
    config = sample["root"] / "coarse.yaml"
    config.write_text("map: {voxel_size_m: 0.04}\n")  # a lighter map keeps the test short
    args = ["map", str(sample["recording"]), "--rig", str(sample["rig"]), "--out", str(out)]
    assert main([*args, "--truth", str(sample["truth"]), "--config", str(config)]) == 0
    assert "real-time factor" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == [
        "config.resolved.yaml",
        "map.ply",
        "quality.json",
        "trajectory.tum",
    ]
    # the trajectory: base_link in the map frame, one pose per sweep at its sensor stamp
    trajectory = read_tum(out / "trajectory.tum")
    with open_recording(sample["recording"]) as rec:
        stamps = [m.record.stamp_ns for m in rec.messages(["/velodyne_points"])]
    assert trajectory.stamps_ns.tolist() == stamps
    assert np.allclose(trajectory.T_ref_body[0, :3, 3], 0.0, atol=1e-9)
    # the map: per-point scan counts, intensity and normals
    cloud = read_point_cloud(out / "map.ply")
    assert len(cloud) > 20_000
    assert {"scan_count", "intensity", "normals"} <= set(cloud.fields)
    assert cloud.fields["scan_count"].min() >= 2
    # quality: without ground truth (surface thickness, density) and against it (ATE, RPE)
    quality = json.loads((out / "quality.json").read_text())
    assert quality["map"]["surface_thickness"]["mean_m"] < 0.03
    assert quality["trajectory"]["ate"]["ate_m"] < 0.05
    assert "rpe" in quality["trajectory"]
    assert quality["run"]["poses"] == "lidar"
    # the resolved config runs again as it is: every scale-dependent default is filled in
    resolved = MapJobConfig.model_validate(
        yaml.safe_load((out / "config.resolved.yaml").read_text())
    )
    assert resolved.lidar_odometry.voxel_size_m is not None
    assert resolved.keyframes.distance_m is not None
    assert resolved.map.voxel_size_m == 0.04


def test_map_with_the_recording_poses(sample: dict[str, Path]) -> None:
    out = sample["root"] / "out_recorded"
    args = ["map", str(sample["recording"]), "--rig", str(sample["rig"]), "--out", str(out)]
    assert main([*args, "--poses", "recording", "--truth", str(sample["truth"])]) == 0
    quality = json.loads((out / "quality.json").read_text())
    assert quality["run"]["poses"] == "recording"
    # the sample's odometry is its ground truth
    assert quality["trajectory"]["ate"]["ate_m"] < 1e-3
    # every recorded pose (50 Hz over 3 s), the 30 sweeps' stamps among them: cameras that
    # fire between sweeps find their poses
    stamps = read_tum(out / "trajectory.tum").stamps_ns
    assert stamps.size == 150
    sweeps = 1_700_000_000_000_000_000 + 100_000_000 * np.arange(30)
    assert np.isin(sweeps, stamps).all()


def test_lost_odometry_stops_with_where_and_why(
    sample: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    out = sample["root"] / "out_lost"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    config = sample["root"] / "strict.yaml"
    # a robot that may not move faster than 1 cm/s: the first real motion is "lost"
    config.write_text("lidar_odometry: {max_speed_m_s: 0.01}\n")
    args = ["map", str(sample["recording"]), "--rig", str(sample["rig"]), "--out", str(out)]
    assert main([*args, "--config", str(config)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("anomap: error: odometry lost at scan 1 (stamp 1700000000100000000 ns)")
    assert "\n" not in err
    # nothing half-written: the folder is as it was
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".out_lost.partial")]


def test_a_typo_in_the_config_is_one_line(
    sample: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    config = sample["root"] / "typo.yaml"
    config.write_text("lidar_odometry: {voxel_size: 0.2}\n")
    args = ["map", str(sample["recording"]), "--rig", str(sample["rig"]), "--out", "x"]
    assert main([*args, "--config", str(config)]) == 2
    assert "did you mean 'voxel_size_m'" in capsys.readouterr().err


def test_poses_from_tf_compose_map_odom_base() -> None:
    from anomap.core.records import TransformRecord, TransformsRecord
    from anomap.core.transforms import make_T
    from anomap.mapping.recorded_poses import recorded_trajectory

    T_map_odom = make_T(np.eye(3), [10.0, 0.0, 0.0])
    records = [TransformsRecord(0, (TransformRecord(0, "map", "odom", T_map_odom, static=True),))]
    for k in range(5):
        T = make_T(np.eye(3), [0.1 * k, 0.0, 0.0])
        records.append(
            TransformsRecord(k * 100, (TransformRecord(k * 100, "odom", "base_link", T),))
        )
    trajectory = recorded_trajectory(records, base_frame="base_link", from_tf=True)
    assert trajectory.frame_id == "map"
    assert trajectory.stamps_ns.tolist() == [0, 100, 200, 300, 400]
    assert np.allclose(trajectory.T_ref_body[:, 0, 3], [10.0, 10.1, 10.2, 10.3, 10.4])
    # only odom above the base: the poses are in odom
    odom_only = recorded_trajectory(records[1:], base_frame="base_link", from_tf=True)
    assert odom_only.frame_id == "odom"


@pytest.mark.parametrize(
    ("counts", "expected"),
    [
        ({"lidar": 600, "depth": 8, "odometry": 1300}, "lidar"),
        ({"depth": 600, "odometry": 3000}, "rgbd"),  # a continuous depth stream
        ({"depth": 8, "odometry": 1300}, "recording"),  # stop-and-capture
        ({"depth": 8}, "rgbd"),
        ({"odometry": 100}, "recording"),
    ],
)
def test_auto_pose_source(counts: dict[str, int], expected: str) -> None:
    from anomap.jobs.map import choose_pose_source
    from anomap.mapping.config import MapJobConfig
    from anomap.rig.resolution import RigResolution, SensorResolution

    def sensor(kind: str, n: int) -> SensorResolution:
        return SensorResolution(
            kind, kind, f"/{kind}", "any", n, kind, None, None, None, None, None, None
        )

    res = RigResolution("base_link", tuple(sensor(k, n) for k, n in counts.items()))
    assert choose_pose_source(MapJobConfig(), res) == expected
