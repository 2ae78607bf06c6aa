"""Platform trajectories: shape, smoothness (the IMU differentiates them), speeds, the lawnmower's
overlaps, the stop-and-capture protocol."""

from __future__ import annotations

import math

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.sim.platforms import (
    PlatformConfig,
    drone_lawnmower,
    ground_route,
    handheld_walk,
    lawnmower_lines,
    ramp_warp,
    smootherstep,
    stop_and_capture,
)

ROUTE = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 3.0, 0.0], [0.0, 3.0, 0.0]])


def _rng(k: int = 0) -> np.random.Generator:
    return np.random.default_rng([7, 0, k])


def _platforms() -> dict[str, object]:
    return {
        "ground_route": ground_route(ROUTE),
        "handheld_walk": handheld_walk(ROUTE, rng=_rng()),
        "drone_lawnmower": drone_lawnmower(
            ROUTE, footprint_fov_deg=(60.0, 45.0), frame_rate_hz=5.0
        ),
        "stop_and_capture": stop_and_capture(ROUTE[:2], rng=_rng()),
    }


def _accel(platform: object, t: np.ndarray, h: float = 1e-3) -> np.ndarray:
    p = [platform.pose(t + d)[:, :3, 3] for d in (-h, 0.0, h)]  # type: ignore[attr-defined]
    return (p[2] - 2 * p[1] + p[0]) / h**2


@pytest.mark.parametrize(
    "name", ["ground_route", "handheld_walk", "drone_lawnmower", "stop_and_capture"]
)
def test_poses_are_rigid_and_c2_smooth(name: str) -> None:
    platform = _platforms()[name]
    duration = platform.duration_s  # type: ignore[attr-defined]
    t = np.linspace(0.0, duration, 4001)
    T = platform.pose(t)  # type: ignore[attr-defined]
    assert T.shape == (t.size, 4, 4)
    R = T[:, :3, :3]
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.all(T[:, 3] == [0, 0, 0, 1])
    # continuous acceleration: neighbouring samples differ by jerk * dt, never by a jump
    a = _accel(platform, t)
    dt = t[1] - t[0]
    assert np.abs(np.diff(a, axis=0)).max() < 50.0 * dt + 1e-3
    assert np.abs(a).max() < 5.0
    # continuous angular rate: rotation between consecutive samples changes smoothly
    dR = np.einsum("nji,njk->nik", R[:-1], R[1:])
    rate = np.stack([dR[:, 2, 1], dR[:, 0, 2], dR[:, 1, 0]], axis=1) / dt
    assert np.abs(np.diff(rate, axis=0)).max() < 50.0 * dt + 1e-3


def test_smootherstep_and_warp() -> None:
    s, ds, dds = smootherstep(np.array([0.0, 0.5, 1.0]))
    assert s.tolist() == [0.0, 0.5, 1.0]
    assert ds[0] == ds[2] == 0.0 and dds[0] == dds[2] == 0.0
    t = np.linspace(0.0, 10.0, 10001)
    w, rate, acc = ramp_warp(t, duration_s=10.0, ramp_s=2.0)
    assert w[0] == 0.0 and w[-1] == pytest.approx(1.0)
    assert np.allclose(np.gradient(w, t), rate, atol=1e-4)
    assert np.allclose(np.gradient(rate, t), acc, atol=1e-3)
    assert rate[0] == 0.0 and rate[-1] == pytest.approx(0.0)


def test_ground_route_speed_height_and_ends() -> None:
    cfg = PlatformConfig(ground_speed_m_s=0.4, base_height_m=0.5, gait_bob_m=0.0)
    route = ground_route(ROUTE, cfg)
    T = route.pose(np.array([0.0, route.duration_s]))
    assert T[0, :3, 3] == pytest.approx([0.0, 0.0, 0.5])
    assert T[1, :3, 3] == pytest.approx([0.0, 3.0, 0.5])
    # starts facing the first leg (+x), at rest
    assert T[0, :3, 0] == pytest.approx([1.0, 0.0, 0.0])
    t = np.linspace(0.0, route.duration_s, 2001)
    p = route.pose(t)[:, :3, 3]
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
    assert speed.max() == pytest.approx(0.4, rel=0.05)
    assert speed[:5].max() < 0.02
    assert np.allclose(p[:, 2], 0.5)
    # heading follows the direction of travel
    v = np.diff(p, axis=0)
    moving = speed > 0.1
    x_axis = route.pose(t[:-1])[:, :3, 0]
    cos = np.einsum("ij,ij->i", v[moving], x_axis[moving]) / np.linalg.norm(v[moving], axis=1)
    assert cos.min() > 0.99


def test_ground_route_gait_bob() -> None:
    route = ground_route(ROUTE, PlatformConfig(gait_bob_m=0.01))
    z = route.pose(np.linspace(0, route.duration_s, 5001))[:, 2, 3]
    assert z.max() - z.min() == pytest.approx(0.02, abs=2e-3)


def test_handheld_bob_and_sway() -> None:
    cfg = PlatformConfig(walk_height_m=1.4, bob_m=0.02)
    walk = handheld_walk(ROUTE, cfg, rng=_rng())
    t = np.linspace(0.3 * walk.duration_s, 0.4 * walk.duration_s, 2000)
    z = walk.pose(t)[:, 2, 3]
    assert 1.37 < z.min() < z.max() < 1.43
    assert z.max() - z.min() > 0.03
    # the same rng gives the same walk; another one, other phases
    assert np.array_equal(walk.pose(t), handheld_walk(ROUTE, cfg, rng=_rng()).pose(t))
    assert not np.array_equal(walk.pose(t), handheld_walk(ROUTE, cfg, rng=_rng(1)).pose(t))


def test_lawnmower_spacing_speed_and_nadir_altitude() -> None:
    cfg = PlatformConfig(altitude_m=2.0, side_overlap=0.6, forward_overlap=0.8, drone_speed_m_s=5.0)
    area = np.array([[0.0, 0.0, 1.0], [10.0, 4.0, 1.0]])
    drone = drone_lawnmower(area, cfg, footprint_fov_deg=(60.0, 45.0), frame_rate_hz=2.0)
    footprint_across = 2 * 2.0 * math.tan(math.radians(30.0))
    footprint_along = 2 * 2.0 * math.tan(math.radians(22.5))
    assert drone.line_spacing_m == pytest.approx(footprint_across * 0.4)
    assert drone.speed_m_s == pytest.approx(footprint_along * 0.2 * 2.0)
    t = np.linspace(0.0, drone.duration_s, 4001)
    T = drone.pose(t)
    assert np.allclose(T[:, 2, 3], 3.0)
    p = T[:, :3, 3]
    assert p[:, 0].min() > -1e-6 and p[:, 0].max() < 10 + 1e-6
    assert p[:, 1].min() > -1e-6 and p[:, 1].max() < 4 + 1e-6
    # the body stays near level (tilts only into accelerations) and keeps its heading
    assert np.degrees(np.arccos(T[:, 2, 2])).max() < 10.0
    assert T[:, 1, 0].__abs__().max() < 0.2
    # lines along the long side (x), enough of them to cover the width
    turns, direction, width = lawnmower_lines(area, spacing_m=drone.line_spacing_m)
    assert direction.tolist() == [1.0, 0.0, 0.0]
    assert width == 4.0
    n_lines = len(turns) // 2
    assert (n_lines - 1) * drone.line_spacing_m >= width - 1e-9 or n_lines >= 2


def test_stop_and_capture_protocol() -> None:
    cfg = PlatformConfig(captures_per_point=3, dwell_s=2.0, settle_s=0.5, shift_m=0.05)
    points = np.array([[1.0, 1.0, 0.3], [3.0, 1.0, 0.3]])
    sc = stop_and_capture(points, cfg, rng=_rng())
    assert len(sc.capture_times_s) == 6
    assert sc.capture_point == (0, 0, 0, 1, 1, 1)
    for t_c, k in zip(sc.capture_times_s, sc.capture_point, strict=True):
        # stationary during the capture window
        T = sc.pose(np.array([t_c - 0.4, t_c, t_c + 1.4]))
        assert np.allclose(T[0], T[1]) and np.allclose(T[1], T[2])
        shift = np.linalg.norm(T[1, :2, 3] - points[k, :2])
        assert shift <= 0.05 + 0.005 * math.sqrt(2) + 1e-12
        assert T[1, 2, 3] == 0.3
    shifts = [sc.pose(np.array([t]))[0, :2, 3] for t in sc.capture_times_s[:3]]
    assert not np.allclose(shifts[0], shifts[1])  # randomised between captures
    assert sc.duration_s == pytest.approx(sc.capture_times_s[-1] - 0.5 + 2.0)


def test_empty_route_is_an_input_error() -> None:
    with pytest.raises(InputError, match="waypoint"):
        ground_route(np.zeros((0, 3)))
    with pytest.raises(InputError, match="capture point"):
        stop_and_capture(np.zeros((0, 3)), rng=_rng())
