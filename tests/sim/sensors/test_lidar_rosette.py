"""The Livox-like rosette LiDAR: within its circular field of view, and not repeating."""

from __future__ import annotations

import math

import numpy as np

from anomap.sim.platforms import PlatformConfig, ground_route
from anomap.sim.sensors.lidar import LIVOX_MID70


def _dirs(t0: float) -> np.ndarray:
    _, az, el, _ = LIVOX_MID70.firing_pattern(t0)
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], 1)


def test_rosette_fills_its_field_of_view_and_does_not_repeat() -> None:
    d0 = _dirs(0.0)
    assert d0.shape == (10_000, 3)
    off_axis = np.degrees(np.arccos(np.clip(d0[:, 0], -1, 1)))
    assert off_axis.max() <= LIVOX_MID70.rosette_fov_deg / 2 + 1e-6
    assert off_axis.min() < 1.0 and off_axis.max() > 34.0  # centre to rim
    d1 = _dirs(LIVOX_MID70.sweep_duration_s)
    assert float(np.mean(np.linalg.norm(d1 - d0, axis=1))) > 0.05  # the next frame looks elsewhere


def test_gait_roll_and_pitch_default_level() -> None:
    waypoints = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 4.0, 0.0]])
    t = np.linspace(3.0, 6.0, 50)
    level = ground_route(waypoints).pose(t)
    rocking = ground_route(waypoints, PlatformConfig(gait_roll_deg=2.0, gait_pitch_deg=1.0)).pose(t)
    np.testing.assert_allclose(level[:, :3, 3], rocking[:, :3, 3])
    tilt = np.degrees(np.arccos(np.clip(rocking[:, 2, 2], -1, 1)))
    assert 1.0 < float(tilt.max()) <= math.hypot(2.0, 1.0) + 0.01
    assert float(np.abs(level[:, 2, 2] - 1.0).max()) < 1e-9
