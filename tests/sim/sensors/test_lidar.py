"""LiDAR sweeps: returns lie on their labelled surfaces, motion distortion, determinism."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from anomap.core.transforms import transform_points
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import Material, Scene
from anomap.sim.sensors.lidar import OS1_32, VLP16, render_sweep

from .conftest import CABINET_ID, ROOM_ID, make_scene

T_STATIC = np.eye(4)
T_STATIC[:3, 3] = (-1.0, -0.5, 1.0)
# float32 positions in the bag are not applied here, but the truth checks allow 10 µm anyway.
SLACK_M = 1e-5


def _static(times: np.ndarray) -> np.ndarray:
    return np.repeat(T_STATIC[None], len(times), axis=0)


def _moving(times: np.ndarray) -> np.ndarray:
    # 1.5 m/s forward while yawing at 1 rad/s: a fast robot, a strongly distorted sweep.
    T = np.repeat(T_STATIC[None], len(times), axis=0)
    T[:, :3, :3] = Rotation.from_euler("z", 1.0 * np.asarray(times)[:, None]).as_matrix()
    T[:, 0, 3] += 1.5 * times
    return T


def test_static_sweep_returns_lie_on_their_labelled_surfaces(
    raycaster: SceneRaycaster, scene: Scene, distance_to_object: Callable[..., np.ndarray]
) -> None:
    sweep = render_sweep(raycaster, scene, VLP16, _static, 0.0, np.random.default_rng(1))
    cloud = sweep.cloud
    assert 0.95 * 16 * 1808 < len(sweep) <= 16 * 1808
    assert cloud.fields["intensity"].dtype == np.float32
    assert cloud.fields["ring"].dtype == np.uint16
    assert cloud.fields["time_offset_s"].dtype == np.float32
    assert set(np.unique(cloud.fields["ring"])) == set(range(16))
    t = cloud.fields["time_offset_s"]
    assert t.min() >= 0 and t.max() < VLP16.sweep_duration_s
    assert set(np.unique(sweep.instance_id)) == {ROOM_ID, CABINET_ID}
    p_map = transform_points(T_STATIC, cloud.positions)
    d = distance_to_object(sweep.instance_id, p_map)
    assert d.max() <= 3 * VLP16.range_sigma_m + SLACK_M
    # the noise is there, along the ray, at the model's σ
    err = np.linalg.norm(cloud.positions, axis=1) - sweep.range_true_m
    assert 0.8 * VLP16.range_sigma_m < err.std() < 1.1 * VLP16.range_sigma_m
    np.testing.assert_allclose(
        np.linalg.norm(sweep.point_true_map - T_STATIC[:3, 3], axis=1), sweep.range_true_m
    )


def test_motion_distortion_and_deskew(
    raycaster: SceneRaycaster, scene: Scene, distance_to_object: Callable[..., np.ndarray]
) -> None:
    static = render_sweep(raycaster, scene, VLP16, _static, 0.0, np.random.default_rng(2))
    moving = render_sweep(raycaster, scene, VLP16, _moving, 0.0, np.random.default_rng(2))
    n = min(len(static), len(moving))
    assert np.abs(static.cloud.positions[:n] - moving.cloud.positions[:n]).max() > 0.1
    dt = moving.cloud.fields["time_offset_s"].astype(np.float64)
    # Read as if all in the frame at the stamp, the points are smeared off the surfaces...
    naive = transform_points(moving.T_map_sensor_t0, moving.cloud.positions)
    assert distance_to_object(moving.instance_id, naive).max() > 0.2
    # ...mapped with the pose at each point's own time they are back on them.
    deskewed = transform_points(_moving(0.0 + dt), moving.cloud.positions)
    d = distance_to_object(moving.instance_id, deskewed)
    assert d.max() <= 3 * VLP16.range_sigma_m + SLACK_M


def test_os1_sweep_rings_timing_and_intensity_falloff(
    raycaster: SceneRaycaster, scene: Scene
) -> None:
    sweep = render_sweep(raycaster, scene, OS1_32, _static, 5.0, np.random.default_rng(3))
    assert set(np.unique(sweep.cloud.fields["ring"])) == set(range(32))
    # all beams of a column fire together: 1024 distinct times
    assert np.unique(sweep.cloud.fields["time_offset_s"]).size == 1024
    assert sweep.t0_s == 5.0
    far = sweep.range_true_m > 4.0
    rho = 0.6  # the room's walls
    bound = OS1_32.intensity_scale * rho * (2.0 / sweep.range_true_m[far]) ** 2 * 1.3
    on_room = sweep.instance_id[far] == ROOM_ID
    assert np.all(sweep.cloud.fields["intensity"][far][on_room] <= bound[on_room])


def test_dark_objects_return_nothing_and_min_range(scene: Scene) -> None:
    cabinet = scene.object(CABINET_ID)
    dark = dataclasses.replace(cabinet, material=Material("black", lidar_reflectivity=0.0))
    dark_scene = dataclasses.replace(scene, objects=(scene.object(ROOM_ID), dark))
    sweep = render_sweep(
        SceneRaycaster(dark_scene), dark_scene, VLP16, _static, 0.0, np.random.default_rng(4)
    )
    assert CABINET_ID not in set(np.unique(sweep.instance_id))
    assert sweep.range_true_m.min() >= VLP16.range_min_m


def test_same_seed_same_sweep(raycaster: SceneRaycaster) -> None:
    scene = make_scene()
    a = render_sweep(raycaster, scene, VLP16, _moving, 0.3, np.random.default_rng(7))
    b = render_sweep(raycaster, scene, VLP16, _moving, 0.3, np.random.default_rng(7))
    c = render_sweep(raycaster, scene, VLP16, _moving, 0.3, np.random.default_rng(8))
    np.testing.assert_array_equal(a.cloud.positions, b.cloud.positions)
    for name in ("intensity", "ring", "time_offset_s"):
        np.testing.assert_array_equal(a.cloud.fields[name], b.cloud.fields[name])
    np.testing.assert_array_equal(a.instance_id, b.instance_id)
    assert len(a) != len(c) or not np.array_equal(a.cloud.positions, c.cloud.positions)
