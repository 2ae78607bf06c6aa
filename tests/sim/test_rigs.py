"""Simulated rigs: mountings per platform, camera intrinsics, topics, rates, the rig file."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.rig.model import Rig
from anomap.sim.rigs import (
    SENSOR_KEYS,
    RigConfig,
    build_sim_rig,
    camera_rotation,
    check_sensor_keys,
)

ALL = ("lidar_vlp16", "rgb", "depth_l515", "thermal_lepton", "acoustic", "imu", "env")


def _optical_axis(T: np.ndarray) -> np.ndarray:
    return T[:3, :3] @ np.array([0.0, 0.0, 1.0])


@pytest.mark.parametrize(
    ("platform", "axis"),
    [
        ("ground_route", [np.cos(np.radians(5)), 0.0, -np.sin(np.radians(5))]),
        ("handheld_walk", [np.cos(np.radians(10)), 0.0, -np.sin(np.radians(10))]),
        ("drone_lawnmower", [0.0, 0.0, -1.0]),
        ("stop_and_capture", [1.0, 0.0, 0.0]),
    ],
)
def test_cameras_look_where_the_platform_needs(platform: str, axis: list[float]) -> None:
    rig = build_sim_rig(ALL, platform, mast_height_m=2.5)
    for name in ("rgb", "depth", "thermal", "acoustic"):
        T = rig.sensor(name).T_base_sensor
        R = T[:3, :3]
        assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
        assert _optical_axis(T) == pytest.approx(axis, abs=1e-12)
        # image x is horizontal (no roll)
        assert (R @ [1.0, 0.0, 0.0])[2] == pytest.approx(0.0, abs=1e-12)
    if platform == "stop_and_capture":
        assert rig.sensor("rgb").T_base_sensor[2, 3] == pytest.approx(2.5)
    if platform == "drone_lawnmower":
        # nadir: the top of the image points forward
        assert rig.sensor("rgb").T_base_sensor[:3, :3] @ [0, -1.0, 0] == pytest.approx([1, 0, 0])


def test_camera_rotation_forward_is_the_optical_convention() -> None:
    R = camera_rotation(0.0, 0.0)
    assert np.allclose(R @ [1, 0, 0], [0, -1, 0])  # x right
    assert np.allclose(R @ [0, 1, 0], [0, 0, -1])  # y down
    assert np.allclose(R @ [0, 0, 1], [1, 0, 0])  # z forward
    left_up = camera_rotation(15.0, 90.0) @ [0, 0, 1]
    assert left_up == pytest.approx([0.0, np.cos(np.radians(15)), np.sin(np.radians(15))])


def test_rig_file_topics_units_and_tf_static() -> None:
    rig = build_sim_rig(ALL, "ground_route")
    model = rig.rig()
    assert isinstance(model, Rig)
    Rig.model_validate(model.to_yaml_dict())  # what rig.yaml holds reads back
    sensors = model.sensors
    assert sensors["thermal"].units == "centikelvin"
    assert sensors["thermal"].camera_info_topic == "/thermal/camera_info"
    assert sensors["depth"].units == "mm"
    assert sensors["acoustic"].units == "db"
    assert sensors["lidar"].topic == "/velodyne_points"
    assert sensors["odometry"].topic == "/odom"
    assert {"env_temperature", "env_humidity", "imu", "rgb"} <= set(sensors)
    tf = rig.tf_static(123)
    frames = {t.child_frame for t in tf.transforms}
    assert frames == {s.spec.frame_id for s in rig.sensors}
    assert all(t.parent_frame == "base_link" and t.static for t in tf.transforms)


def test_intrinsics_rates_and_encodings() -> None:
    rig = build_sim_rig(ALL, "ground_route")
    rgb = rig.sensor("rgb")
    assert rgb.camera is not None
    assert rgb.camera.distortion_model == "plumb_bob" and rgb.camera.D[0] < 0
    assert (rgb.camera.width, rgb.camera.height) == (1920, 1080)
    info = rgb.camera_info(5)
    assert info.frame_id == "camera_color_optical_frame" and info.K[0, 0] == rgb.camera.fx
    thermal = rig.sensor("thermal")
    assert thermal.camera is not None and thermal.camera.distortion_model == "none"
    assert thermal.spec.encoding == "16UC1" and rig.sensor("depth").spec.encoding == "16UC1"
    assert rig.sensor("acoustic").spec.encoding == "32FC1" and rgb.spec.encoding == "rgb8"
    rates = {s.name: s.spec.rate_hz for s in rig.sensors}
    assert rates["lidar"] == 10.0 and rates["imu"] == 200.0 and rates["env_temperature"] == 1.0
    assert 2.0 <= rates["thermal"] <= 9.0 and 2.0 <= rates["acoustic"] <= 9.0
    assert 5.0 <= rates["rgb"] <= 30.0 and 5.0 <= rates["depth"] <= 30.0
    assert rig.sensor("lidar").spec.log_delay_ns == 100_000_000
    assert rgb.spec.log_delay_ns == 20_000_000


def test_scale_shrinks_images_and_lidar_but_not_below_64_px() -> None:
    rig = build_sim_rig(ALL, "ground_route", scale=0.25)
    rgb = rig.sensor("rgb").camera
    assert rgb is not None and (rgb.width, rgb.height) == (480, 270)
    acoustic = rig.sensor("acoustic").camera
    assert acoustic is not None and acoustic.width == 64  # the native 64 x 48 array
    thermal = rig.sensor("thermal").camera
    assert thermal is not None and thermal.width == 64
    lidar = rig.sensor("lidar").model
    assert lidar.blocks_per_sweep == 452
    assert lidar.sweep_duration_s == pytest.approx(1808 * 55.296e-6)


def test_ouster_brings_its_own_imu_and_rates_override() -> None:
    rig = build_sim_rig(
        ("lidar_os1_32", "imu", "thermal_a70"), "ground_route", RigConfig(rates_hz={"thermal": 9.0})
    )
    imu = rig.sensor("imu")
    assert imu.spec.topic == "/ouster/imu" and imu.spec.rate_hz == 100.0
    lidar = rig.sensor("lidar")
    assert np.linalg.norm(imu.T_base_sensor[:3, 3] - lidar.T_base_sensor[:3, 3]) < 0.02
    assert rig.sensor("thermal").spec.rate_hz == 9.0
    assert rig.sensor("thermal").period_ns == round(1e9 / 9.0)
    assert lidar.spec.layout == "ouster"


def test_bad_sensor_lists_name_the_choices() -> None:
    with pytest.raises(InputError, match=r"unknown sensor 'lidar_vlp32'.*lidar_vlp16"):
        check_sensor_keys(["lidar_vlp32"])
    with pytest.raises(InputError, match="both a thermal"):
        check_sensor_keys(["thermal_a70", "thermal_lepton"])
    with pytest.raises(InputError, match="rates_hz names radar"):
        build_sim_rig(["rgb"], "ground_route", RigConfig(rates_hz={"radar": 1.0}))
    with pytest.raises(InputError, match="scale"):
        build_sim_rig(["rgb"], "ground_route", scale=2.0)
    assert set(SENSOR_KEYS) >= set(ALL)
