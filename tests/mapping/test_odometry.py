"""LiDAR odometry on the sample room: accuracy, sensor stamps, and bad input (empty scans, time
jumps, missing IMU, a jump in the data)."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from anomap.core.pointcloud import PointCloud
from anomap.core.records import ImuRecord, ScanRecord
from anomap.core.trajectory import Trajectory
from anomap.core.transforms import invert_T
from anomap.errors import DataQualityWarning, MappingError
from anomap.mapping.config import KeyframeConfig, LidarOdometryConfig
from anomap.mapping.metrics import ate
from anomap.mapping.odometry import (
    LidarOdometryResult,
    resolve_lidar_config,
    run_lidar_odometry,
)
from anomap.sim.sample import EXTRINSICS, START_NS, sample_messages, sample_T_odom_base

T_BASE_LIDAR = EXTRINSICS["velodyne"]
T_BASE_IMU = EXTRINSICS["imu_link"]
Stream = list[ScanRecord | ImuRecord]


@pytest.fixture(scope="module")
def stream() -> Stream:
    """3 s of the sample room: 30 VLP-16 sweeps (real per-point time) and 300 IMU samples."""
    return [
        record
        for _, _, topic, record in sample_messages(3.0, seed=0)
        if topic in ("/velodyne_points", "/imu/data")
    ]


def scans_of(stream: Stream) -> list[ScanRecord]:
    return [r for r in stream if isinstance(r, ScanRecord)]


def odometry(records: Stream, *, imu: bool = True, **config: object) -> LidarOdometryResult:
    return run_lidar_odometry(
        records,
        config=LidarOdometryConfig.model_validate(config),
        keyframe_config=KeyframeConfig(),
        T_base_lidar=T_BASE_LIDAR,
        T_base_imu=T_BASE_IMU if imu else None,
    )


def ate_m(result: LidarOdometryResult) -> float:
    """ATE (SE(3)-aligned) of the base trajectory against the sample's ground truth."""
    est = Trajectory(result.stamps_ns, result.T_odom_lidar @ invert_T(T_BASE_LIDAR), "odom")
    truth_stamps = START_NS + np.arange(0, 4_000_000_000, 20_000_000, dtype=np.int64)
    truth = Trajectory(truth_stamps, sample_T_odom_base((truth_stamps - START_NS) / 1e9), "odom")
    return ate(est, truth, align="se3").translation.rmse


def test_odometry_follows_the_sample_robot_at_sensor_stamps(stream: Stream) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataQualityWarning)
        result = odometry(stream)
    scans = scans_of(stream)
    # trajectory stamps are the sweeps' header stamps (sensor time), one per sweep
    assert result.stamps_ns.tolist() == [s.stamp_ns for s in scans]
    assert result.stats.imu_used >= len(scans) - 2
    assert ate_m(result) < 0.03
    # gravity from the IMU: the odometry frame levelled to within a degree
    up = result.R_level_odom.T @ np.array([0.0, 0.0, 1.0])
    assert np.degrees(np.arccos(up[2])) < 1.0
    assert len(result.keyframes) >= 2


def test_the_scale_comes_from_the_site_not_the_sensor() -> None:
    # a 10 x 7 m room: 95 % of the returns within ~6 m
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(5000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    points = directions * rng.uniform(1.0, 6.3, size=(5000, 1))
    resolved = resolve_lidar_config(LidarOdometryConfig(), points)
    assert resolved.voxel_size_m is not None and 0.15 <= resolved.voxel_size_m <= 0.25
    assert resolved.max_range_m is not None and resolved.max_range_m < 12.0
    assert resolved.initial_threshold_m == pytest.approx(2 * resolved.voxel_size_m, rel=0.01)
    # a user's value is kept
    assert resolve_lidar_config(LidarOdometryConfig(voxel_size_m=0.5), points).voxel_size_m == 0.5


def test_scans_without_points_are_skipped_with_a_warning(stream: Stream) -> None:
    scans = scans_of(stream)
    empty = {scans[10].stamp_ns, scans[11].stamp_ns}
    records: Stream = [
        dataclasses.replace(r, cloud=PointCloud(np.zeros((0, 3))))
        if isinstance(r, ScanRecord) and r.stamp_ns in empty
        else r
        for r in stream
    ]
    with pytest.warns(DataQualityWarning) as caught:
        result = odometry(records)
    messages = [str(w.message) for w in caught]
    assert any(
        "2 of 30 scans had too few points and were skipped (first: scan 10" in m for m in messages
    )
    assert any("time jump" in m for m in messages)  # the sweeps missing between 9 and 12
    assert result.stats.skipped_empty == 2
    assert len(result.stamps_ns) == len(scans) - 2
    assert ate_m(result) < 0.03


def test_a_stamp_going_back_is_skipped_with_a_warning(stream: Stream) -> None:
    scans = scans_of(stream)
    bad = dataclasses.replace(scans[15], stamp_ns=scans[15].stamp_ns - 500_000_000)
    records: Stream = [bad if r is scans[15] else r for r in stream]
    with pytest.warns(DataQualityWarning, match=r"went back in time.*scan 15"):
        result = odometry(records)
    assert result.stats.skipped_time == 1
    assert ate_m(result) < 0.03


def test_a_short_time_jump_is_bridged_with_a_warning(stream: Stream) -> None:
    scans = scans_of(stream)
    dropped = {s.stamp_ns for s in scans[12:16]}  # 0.5 s without sweeps
    records: Stream = [
        r for r in stream if not (isinstance(r, ScanRecord) and r.stamp_ns in dropped)
    ]
    with pytest.warns(DataQualityWarning, match=r"time jump"):
        result = odometry(records)
    assert len(result.stamps_ns) == len(scans) - 4
    assert ate_m(result) < 0.03


def test_a_long_time_jump_stops_with_scan_and_stamp(stream: Stream) -> None:
    scans = scans_of(stream)
    dropped = {s.stamp_ns for s in scans[8:22]}  # 1.5 s without sweeps
    records: Stream = [
        r for r in stream if not (isinstance(r, ScanRecord) and r.stamp_ns in dropped)
    ]
    with pytest.raises(MappingError, match=rf"scan 8 \(stamp {scans[22].stamp_ns} ns\).*1\.5"):
        odometry(records)


def test_missing_imu_continues_with_a_warning(stream: Stream) -> None:
    # the rig has no IMU
    with pytest.warns(DataQualityWarning, match="no IMU in the rig"):
        result = odometry(stream, imu=False)
    assert result.stats.imu_used == 0
    assert ate_m(result) < 0.05
    # the rig has one, the recording sends nothing on its topic
    only_scans: Stream = list(scans_of(stream))
    with pytest.warns(DataQualityWarning, match="IMU sent no samples"):
        result = odometry(only_scans)
    assert ate_m(result) < 0.05


def test_a_jump_in_the_data_stops_the_odometry(stream: Stream) -> None:
    # from scan 20 on, the sweeps come from a sensor turned by 60 degrees: the IMU says it did
    # not turn, so no registration can be right
    c, s = np.cos(np.radians(60)), np.sin(np.radians(60))
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    scans = scans_of(stream)
    turned = {x.stamp_ns for x in scans[20:]}
    records: Stream = [
        dataclasses.replace(r, cloud=PointCloud(r.cloud.positions @ R.T, dict(r.cloud.fields)))
        if isinstance(r, ScanRecord) and r.stamp_ns in turned
        else r
        for r in stream
    ]
    with pytest.raises(MappingError, match=r"odometry lost at scan 2\d \(stamp \d+ ns\)"):
        odometry(records)


def test_floor_and_ceiling_filter_for_registration(stream: Stream) -> None:
    # TA-Mapping: registration on the walls only, between 0.3 m below and 1.5 m above the sensor
    result = odometry(stream, z_limits_m=(-0.3, 1.5))
    assert ate_m(result) < 0.05


def test_points_per_voxel_follow_the_beam_count() -> None:
    from anomap.mapping.odometry import points_per_voxel

    rng = np.random.default_rng(0)
    points = rng.normal(size=(2000, 3)) * 3.0
    assert resolve_lidar_config(LidarOdometryConfig(), points).max_points_per_voxel == 5
    assert resolve_lidar_config(LidarOdometryConfig(), points, rings=16).max_points_per_voxel == 5
    assert resolve_lidar_config(LidarOdometryConfig(), points, rings=32).max_points_per_voxel == 2
    assert points_per_voxel(64) == 2 and points_per_voxel(128) == 2
    # a user's value is kept
    cfg = LidarOdometryConfig(max_points_per_voxel=20)
    assert resolve_lidar_config(cfg, points, rings=32).max_points_per_voxel == 20
