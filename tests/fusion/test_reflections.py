"""Acoustic peaks, triangulation across views, reflections behind a surface, and which source
explains each alarm point; last, the simulator's own acoustic camera on the machine room."""

from __future__ import annotations

import math

import numpy as np
import pytest

from anomap.core.camera import PinholeCamera
from anomap.errors import InputError
from anomap.fusion import AcousticView, FusionConfig
from anomap.fusion.reflections import (
    EXPLAINED_DIRECT,
    EXPLAINED_REFLECTION,
    PeakRays,
    analyse_acoustics,
    closest_point_of_rays,
    explain_acoustic_alarms,
    image_peaks,
    locate_sources,
    mirror_point,
    position_sigma_m,
    ray_residuals,
    segment_crossings,
    triangulate_sources,
)


def gaussian_image(peaks: list[tuple[float, float, float, float]], shape=(48, 64)) -> np.ndarray:
    """SPL image (dB) of Gaussian lobes (u, v, level_db, sigma_px) over a 20 dB floor."""
    v, u = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    power = np.full(shape, 100.0)
    for pu, pv, level, sigma in peaks:
        power += 10 ** (level / 10) * np.exp(-0.5 * ((u - pu) ** 2 + (v - pv) ** 2) / sigma**2)
    return 10 * np.log10(power)


def rays_to(
    targets: list[np.ndarray],
    cameras: np.ndarray,
    rng: np.random.Generator,
    *,
    noise_deg: float = 0.2,
    level_db: float = 58.0,
) -> PeakRays:
    """One ray per (camera, target), with angular noise; frame k is camera k."""
    o, d, f = [], [], []
    for k, c in enumerate(cameras):
        for t in targets:
            v = (t - c) / np.linalg.norm(t - c)
            v = v + rng.normal(0, math.radians(noise_deg), 3)
            o.append(c)
            d.append(v / np.linalg.norm(v))
            f.append(k)
    n = len(o)
    return PeakRays(
        np.array(o),
        np.array(d),
        np.array(f, dtype=np.int64),
        np.full(n, level_db),
        np.full(n, math.radians(3.0)),
        np.zeros((n, 2)),
        np.zeros(n, dtype=bool),
    )


CAMERAS = np.array([[x, 4.0, 0.7] for x in np.linspace(-2.0, 2.0, 9)])
LEAK = np.array([0.3, 1.0, 0.55])
IMAGE = LEAK * [1, 1, -1]  # its mirror image in the floor z = 0


def floor_and_board(rng: np.random.Generator) -> np.ndarray:
    """Map points: the floor z = 0 (3 cm grid) and a board at y = 0.95 behind the leak."""
    x, y = np.meshgrid(np.arange(-3, 3, 0.03), np.arange(0, 5, 0.03))
    floor = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    bx, bz = np.meshgrid(np.arange(-0.5, 1.0, 0.02), np.arange(0.3, 1.1, 0.02))
    board = np.column_stack([bx.ravel(), np.full(bx.size, 0.95), bz.ravel()])
    return np.concatenate([floor, board])


def test_image_peaks_sub_pixel_position_level_and_width() -> None:
    img = gaussian_image(
        [(20.3, 15.7, 60.0, 2.2), (40.0, 30.0, 55.0, 2.2), (63.0, 10.0, 58.0, 2.0)]
    )
    pk = image_peaks(img, min_db=50.0, separation_px=3, fit_window_px=2)
    assert len(pk.level_db) == 3
    np.testing.assert_allclose(pk.uv[0], [20.3, 15.7], atol=0.1)
    assert pk.level_db[0] == pytest.approx(60.0, abs=0.3)
    assert pk.sigma_px[0] == pytest.approx(2.2, rel=0.1)
    assert list(pk.at_border) == [False, True, False]  # strongest first; u = 63 is the edge
    assert np.all(np.diff(pk.level_db) < 0)
    assert not image_peaks(img, min_db=70.0).uv.size
    with pytest.raises(InputError, match="2-D"):
        image_peaks(np.zeros(5), min_db=50.0)


def test_closest_point_of_rays_and_residuals() -> None:
    x = np.array([1.0, 2.0, 3.0])
    o = np.array([[0.0, 0, 0], [5.0, 0, 0], [0.0, 5, 0]])
    d = x - o
    p, cond = closest_point_of_rays(o, d)
    np.testing.assert_allclose(p, x, atol=1e-9)
    assert cond > 0.01
    dist, angle, depth = ray_residuals(x, o, d / np.linalg.norm(d, axis=1, keepdims=True))
    np.testing.assert_allclose(dist, 0.0, atol=1e-9)
    np.testing.assert_allclose(angle, 0.0, atol=1e-6)
    assert np.all(depth > 0)
    parallel, cond = closest_point_of_rays(o, np.tile([0.0, 0.0, 1.0], (3, 1)))
    assert cond < 1e-9 and np.all(np.isnan(parallel))
    # the position uncertainty grows as the parallax shrinks
    wide = position_sigma_m(x, o, d, angle_sigma_rad=0.01)
    narrow_o = np.array([[0.0, -10, 0], [0.1, -10, 0], [0.2, -10, 0]])
    narrow = position_sigma_m(x, narrow_o, x - narrow_o, angle_sigma_rad=0.01)
    assert narrow > 10 * wide


def test_two_sources_triangulate_and_crossings_of_their_rays_do_not() -> None:
    rng = np.random.default_rng(1)
    a, b = np.array([0.3, 1.0, 0.55]), np.array([1.5, 1.8, 0.9])
    rays = rays_to([a, b], CAMERAS, rng)
    tracks = triangulate_sources(rays)
    assert len(tracks) == 2
    found = sorted(tracks, key=lambda t: t.position[0])
    for t, truth in zip(found, (a, b), strict=True):
        assert np.linalg.norm(t.position - truth) < 0.05
        assert len(set(rays.frame_ids[t.rays].tolist())) == t.rays.size == len(CAMERAS)
        assert math.degrees(t.rms_rad) < 0.5 and t.sigma_m < 0.1
    assert not set(found[0].rays.tolist()) & set(found[1].rays.tolist())


def test_too_few_views_or_too_little_parallax_do_not_triangulate() -> None:
    rng = np.random.default_rng(2)
    assert triangulate_sources(rays_to([LEAK], CAMERAS[:2], rng)) == ()
    same_place = np.repeat(CAMERAS[:1], 6, axis=0) + rng.normal(0, 0.01, (6, 3))
    assert triangulate_sources(rays_to([LEAK], same_place, rng)) == ()
    assert triangulate_sources(PeakRays.empty()) == ()


def test_a_source_behind_the_floor_is_a_reflection_of_the_real_one() -> None:
    rng = np.random.default_rng(3)
    points = floor_and_board(rng)
    rays = rays_to([LEAK, IMAGE], CAMERAS, rng)
    analysis = locate_sources(points, rays)
    (direct,) = analysis.sources
    (reflection,) = analysis.reflections
    assert direct.kind == "direct" and direct.blocked_fraction == 0.0
    assert np.linalg.norm(np.asarray(direct.position_m) - LEAK) < 0.05
    assert np.linalg.norm(np.asarray(reflection.position_m) - IMAGE) < 0.05
    assert reflection.blocked_fraction == 1.0
    assert reflection.surface_point_m is not None and abs(reflection.surface_point_m[2]) < 0.01
    np.testing.assert_allclose(reflection.plane_normal, [0, 0, 1], atol=1e-6)
    assert np.linalg.norm(np.asarray(reflection.mirrored_position_m) - LEAK) < 0.05
    assert reflection.source_id == direct.id
    np.testing.assert_allclose(mirror_point([1, 2, -3], [0, 0, 0], [0, 0, 2]), [1, 2, 3])


def test_segment_crossings_skip_both_ends() -> None:
    from scipy.spatial import cKDTree

    floor = np.column_stack([np.repeat(np.arange(-2, 2, 0.02), 1), np.zeros(200), np.zeros(200)])
    tree = cKDTree(floor)
    cams = np.array([[-1.0, 0.0, 1.0], [1.0, 0.0, 1.0]])
    below = segment_crossings(
        tree, cams, [0.0, 0.0, -1.0], radius_m=0.05, near_margin_m=0.3, target_margin_m=0.15
    )
    assert np.all(np.isfinite(below)) and np.all(np.abs(below[:, 2]) < 1e-9)
    on = segment_crossings(
        tree, cams, [0.0, 0.0, 0.0], radius_m=0.05, near_margin_m=0.3, target_margin_m=0.15
    )
    assert np.all(np.isnan(on))  # a source on the floor itself is not behind it


def _views(cameras: np.ndarray) -> list[AcousticView]:
    camera = PinholeCamera.from_fov(64, 48, hfov_deg=90.0, vfov_deg=51.0)
    out = []
    for k, c in enumerate(cameras):
        z = (LEAK - c) / np.linalg.norm(LEAK - c)  # optical axis toward the leak
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        T[:3, 3] = c
        out.append(AcousticView(k, T, camera, peaks_uv=np.zeros((0, 2)), peaks_db=np.zeros(0)))
    return out


def test_alarm_points_are_explained_by_the_source_nearest_in_angle() -> None:
    rng = np.random.default_rng(4)
    points = floor_and_board(rng)
    analysis = locate_sources(points, rays_to([LEAK, IMAGE], CAMERAS, rng))
    views = _views(CAMERAS)
    # points on the board at the leak, and on the floor where frame 4 hears the mirror image
    on_board = np.flatnonzero(
        np.linalg.norm(points - LEAK * [1, 0, 1] - [0, 0.95, 0], axis=1) < 0.1
    )
    c = CAMERAS[4]
    t = c[2] / (c[2] - IMAGE[2])
    crossing = c + t * (IMAGE - c)
    on_floor = np.flatnonzero(np.linalg.norm(points - crossing, axis=1) < 0.05)
    alarm = np.zeros(len(points), dtype=bool)
    alarm[on_board] = alarm[on_floor] = True
    frame = np.full(len(points), 4, dtype=np.int64)
    for frame_of_max in (frame, None):
        ex = explain_acoustic_alarms(points, alarm, analysis, views, frame_of_max=frame_of_max)
        assert np.all(ex.kind[on_board] == EXPLAINED_DIRECT)
        assert np.all(ex.kind[on_floor] == EXPLAINED_REFLECTION)
        assert np.all(ex.index[on_floor] == 0) and np.all(ex.kind[~alarm] == 0)
    unknown = np.full(len(points), 99, dtype=np.int64)  # a frame not among the views: kept
    ex = explain_acoustic_alarms(points, alarm, analysis, views, frame_of_max=unknown)
    assert not ex.kind.any()


def test_analyse_acoustics_refuses_repeated_frames() -> None:
    views = _views(CAMERAS[:2])
    twice = [views[0], views[0]]
    with pytest.raises(InputError, match="distinct frame_id"):
        analyse_acoustics(
            np.zeros((1, 3)), twice, config=FusionConfig().reflections, acoustic_alarm_db=50.0
        )
    with pytest.raises(InputError, match="spl_db"):
        AcousticView(0, np.eye(4), views[0].camera)


def test_the_simulators_acoustic_camera_on_the_machine_room_route() -> None:
    """The sim's own model (image sources, occlusion, PSF, noise) along the simulated route:
    the leak and the suction cup triangulate, the floor's mirror image of the leak is a
    reflection of the leak."""
    from tests.fusion.test_machine_room import sample_surfaces

    from anomap.sim.raycast import SceneRaycaster
    from anomap.sim.sensors.acoustic import render_acoustic
    from anomap.sim.simulate import SimConfig, plan_inspection, resolve_config

    plan = plan_inspection(resolve_config(SimConfig(scene="machine_room")), 0, ())
    sensor = plan.rig.sensor("acoustic")
    raycaster = SceneRaycaster(plan.scene)
    rng = np.random.default_rng(0)
    times = np.arange(0.0, plan.platform.duration_s, sensor.period_ns / 1e9)
    views, heard = [], set()
    for k, T_map_base in enumerate(plan.platform.pose(times)):
        T = T_map_base @ sensor.T_base_sensor
        img = render_acoustic(raycaster, plan.scene, sensor.camera, T, sensor.model, rng)
        views.append(AcousticView(k, T, sensor.camera, spl_db=img.spl_db))
        heard |= {(p.source_index, p.kind) for p in img.peaks if p.in_image and p.level_db > 50}
    assert heard == {(0, "direct"), (0, "reflection"), (1, "direct")}  # leak, its image, suction
    points, _ = sample_surfaces(
        plan.scene, np.random.default_rng(1), shell_per_m2=400.0, object_per_m2=400.0
    )
    analysis = analyse_acoustics(
        points, views, config=FusionConfig().reflections, acoustic_alarm_db=50.0
    )
    truth = {s.label: np.asarray(s.position) for s in plan.scene.sources}
    assert len(analysis.sources) == 2
    leak = min(analysis.sources, key=lambda s: np.linalg.norm(s.position_m - truth["air_leak"]))
    suction = next(s for s in analysis.sources if s is not leak)
    assert np.linalg.norm(leak.position_m - truth["air_leak"]) < 0.3
    assert np.linalg.norm(suction.position_m - truth["suction_cup"]) < 0.1
    (reflection,) = analysis.reflections
    image = truth["air_leak"] * [1, 1, -1]
    assert np.linalg.norm(np.asarray(reflection.position_m) - image) < 0.2
    assert reflection.source_id == leak.id
