"""The machine room of TA-Mapping as synthetic per-point fields: the fusion stage's right answer.

The room's geometry and temperatures come from the simulator's scene (``machine_room.build``:
a hot, leaking test board, a hot silent radiator, a loud cool manipulator, a 40 °C display,
the leak 0.55 m above a hard floor). The acoustic frames are made here without ray tracing: each
source (and its mirror image in the floor, 3 dB weaker) is a Gaussian lobe in angle over a
20 dB floor, the levels falling off as 1/r²; the map points take the SPL of the pixel they
project to when no nearer point covers it (a z-buffer), the maximum over frames, as the
labeling stage does. Other modules' tests import :func:`machine_room_case` from here.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from anomap.core.camera import PinholeCamera
from anomap.fusion import AcousticView, FusionConfig, FusionResult, ModalityValues, fuse
from anomap.sim.rigs import camera_rotation
from anomap.sim.scene import Scene
from anomap.sim.scenes import machine_room
from anomap.sim.surface import surface_temperature_c

CAMERA = PinholeCamera.from_fov(64, 48, hfov_deg=90.0, vfov_deg=51.0)  # Sorama L642 (TA-Mapping)
SIGMA_RAD = math.radians(3.07)  # its main lobe, 1σ
CAMERA_HEIGHT_M = 0.65
PITCH_DEG = -5.0  # forward cameras pitched 5° down (the simulated ground robot)


@dataclass(frozen=True)
class RoomCase:
    scene: Scene
    points: np.ndarray  # (N, 3)
    instance: np.ndarray  # (N,) object of each point
    thermal: ModalityValues
    acoustic: ModalityValues
    views: tuple[AcousticView, ...]
    images: tuple[np.ndarray, ...]

    def expected(self, kind: str) -> list[dict[str, Any]]:
        return [f for f in self.scene.metadata["expected_findings"] if f["kind"] == kind]


def sample_surfaces(
    scene: Scene, rng: np.random.Generator, *, shell_per_m2: float, object_per_m2: float
) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted random points on every object's triangles: (N, 3) and (N,) object ids."""
    pts, ids = [], []
    for obj in scene.objects:
        v, f = obj.vertices, obj.triangles
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        per = shell_per_m2 if obj.label in ("floor", "wall", "ceiling") else object_per_m2
        if obj.label == "ceiling":
            per = shell_per_m2 / 4
        n = rng.poisson(area * per)
        tri = np.repeat(np.arange(len(f)), n)
        r1, r2 = rng.random(tri.size), rng.random(tri.size)
        flip = r1 + r2 > 1
        r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
        pts.append(a[tri] + r1[:, None] * (b - a)[tri] + r2[:, None] * (c - a)[tri])
        ids.append(np.full(tri.size, obj.instance_id))
    return np.concatenate(pts), np.concatenate(ids)


def camera_poses() -> list[np.ndarray]:
    """T_map_cam along the route: facing south at y = 3.8 (board, manipulator), west at
    x = 1.8 (radiator), north at y = 5.0 (display, CNC)."""
    out = []

    def T(x: float, y: float, yaw_deg: float) -> np.ndarray:
        M = np.eye(4)
        M[:3, :3] = camera_rotation(PITCH_DEG, yaw_deg)
        M[:3, 3] = (x, y, CAMERA_HEIGHT_M)
        return M

    out += [T(x, 3.8, -90.0) for x in np.arange(1.5, 8.51, 0.5)]
    out += [T(1.8, y, 180.0) for y in (3.8, 4.2, 4.6, 5.0)]
    out += [T(x, 5.0, 90.0) for x in (6.5, 7.0, 7.5, 8.0)]
    return out


def paths(scene: Scene, camera_m: np.ndarray) -> list[tuple[np.ndarray, float, str]]:
    """(apparent position, level at the camera in dB, kind) of every source and its floor
    image heard at ``camera_m``: spherical spreading, 20 dB outside a source's cone, 3 dB lost
    at the floor."""
    out = []
    lo, hi = np.asarray(scene.bounds_m[0]), np.asarray(scene.bounds_m[1])
    for s in scene.sources:
        x = np.asarray(s.position)
        axis = np.asarray(s.direction) / np.linalg.norm(s.direction)

        def cone(toward: np.ndarray, s: Any = s, axis: np.ndarray = axis) -> float:
            u = toward / np.linalg.norm(toward)
            angle = math.degrees(math.acos(float(np.clip(axis @ u, -1, 1))))
            return 0.0 if s.beam_half_angle_deg >= 180 or angle <= s.beam_half_angle_deg else 20.0

        r = float(np.linalg.norm(x - camera_m))
        out.append((x, s.spl_db_at_1m - 20 * math.log10(r) - cone(camera_m - x), "direct"))
        image = x * [1.0, 1.0, -1.0]
        t = camera_m[2] / (camera_m[2] - image[2])
        q = camera_m + t * (image - camera_m)  # where the path meets the floor
        if np.all(q[:2] > lo[:2]) and np.all(q[:2] < hi[:2]):
            r = float(np.linalg.norm(image - camera_m))
            out.append((image, s.spl_db_at_1m - 20 * math.log10(r) - 3.0 - cone(q - x), "floor"))
    return out


def render_spl(scene: Scene, T_map_cam: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(48, 64) SPL image: Gaussian lobes in angle over a 20 dB floor, 0.5 dB noise."""
    u, v = np.meshgrid(np.arange(CAMERA.width, dtype=float), np.arange(CAMERA.height, dtype=float))
    rays, _ = CAMERA.unproject(np.column_stack([u.ravel(), v.ravel()]))
    rays_map = np.einsum("ij,kj->ki", T_map_cam[:3, :3], rays)
    power = np.full(rays.shape[0], 10.0**2.0)
    for x, level, _ in paths(scene, T_map_cam[:3, 3]):
        d = (x - T_map_cam[:3, 3]) / np.linalg.norm(x - T_map_cam[:3, 3])
        angle = np.arccos(np.clip(rays_map @ d, -1.0, 1.0))
        power += 10.0 ** (level / 10.0) * np.exp(-0.5 * (angle / SIGMA_RAD) ** 2)
    spl = 10 * np.log10(power) + 0.5 * rng.standard_normal(power.size)
    return spl.reshape(CAMERA.height, CAMERA.width)


def visible_pixels(
    points: np.ndarray, T_map_cam: np.ndarray, camera: PinholeCamera = CAMERA
) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the points this camera sees (nearest in a 3x3-dilated 2.5x z-buffer) and their
    pixels (K, 2) int (col, row)."""
    from scipy.ndimage import minimum_filter

    R, t = T_map_cam[:3, :3], T_map_cam[:3, 3]
    p_cam = np.einsum("ji,kj->ki", R, points - t)
    uv, ok = camera.project(p_cam)
    idx = np.flatnonzero(ok)
    rng_m = np.linalg.norm(p_cam[idx], axis=1)
    s = 2.5
    w, h = int(camera.width * s), int(camera.height * s)
    cell = np.clip(np.floor((uv[idx] + 0.5) * s).astype(int), 0, [w - 1, h - 1])
    flat = cell[:, 1] * w + cell[:, 0]
    zbuf = np.full(w * h, np.inf)
    np.minimum.at(zbuf, flat, rng_m)
    zbuf = minimum_filter(zbuf.reshape(h, w), size=3).ravel()
    seen = rng_m <= zbuf[flat] * 1.01 + 0.02
    px = np.clip(np.rint(uv[idx[seen]]).astype(int), 0, [camera.width - 1, camera.height - 1])
    return idx[seen], px


def label_map(
    points: np.ndarray,
    truth_c: np.ndarray,
    poses: list[np.ndarray],
    images: list[np.ndarray],
    camera: PinholeCamera = CAMERA,
) -> tuple[ModalityValues, ModalityValues]:
    """What the labeling stage gives: per point the SPL max / mean / count / frame of max over
    the frames that see it, and the true temperature where any frame sees it (its frame: the
    nearest camera)."""
    n = len(points)
    spl_max = np.full(n, np.nan)
    spl_sum = np.zeros(n)
    spl_frame = np.full(n, -1, dtype=np.int64)
    count = np.zeros(n, dtype=np.int64)
    best_range = np.full(n, np.inf)
    thermal_frame = np.full(n, -1, dtype=np.int64)
    for k, (T, img) in enumerate(zip(poses, images, strict=True)):
        idx, px = visible_pixels(points, T, camera)
        value = img[px[:, 1], px[:, 0]]
        better = ~(value <= spl_max[idx])  # NaN (unseen so far) counts as better
        spl_max[idx[better]] = value[better]
        spl_frame[idx[better]] = k
        spl_sum[idx] += value
        count[idx] += 1
        r = np.linalg.norm(points[idx] - T[:3, 3], axis=1)
        nearer = r < best_range[idx]
        best_range[idx[nearer]] = r[nearer]
        thermal_frame[idx[nearer]] = k
    seen = count > 0
    temperature = np.where(seen, truth_c, np.nan)
    spl_mean = np.where(seen, spl_sum / np.maximum(count, 1), np.nan)
    return (
        ModalityValues(temperature, temperature, count, thermal_frame),
        ModalityValues(spl_max, spl_mean, count, spl_frame),
    )


@functools.lru_cache(maxsize=4)
def machine_room_case(seed: int = 0, state: int = 0) -> RoomCase:
    """The labelled map of the machine room of ``seed`` at ``state`` (module docstring)."""
    scene = machine_room.build(seed=seed, state=state)
    rng = np.random.default_rng([seed, state, 7])
    points, instance = sample_surfaces(scene, rng, shell_per_m2=400.0, object_per_m2=2500.0)
    truth_c = surface_temperature_c(scene, instance, points)
    poses = camera_poses()
    images = [render_spl(scene, T, rng) for T in poses]
    thermal, acoustic = label_map(points, truth_c, poses, images)
    views = [
        AcousticView(frame_id=k, T_map_cam=T, camera=CAMERA, spl_db=img)
        for k, (T, img) in enumerate(zip(poses, images, strict=True))
    ]
    return RoomCase(
        scene=scene,
        points=points,
        instance=instance,
        thermal=thermal,
        acoustic=acoustic,
        views=tuple(views),
        images=tuple(images),
    )


# --------------------------------------------------------------------------------------------
# the right answer


def _nearest(findings: list[Any], position: Any) -> tuple[Any, float]:
    d = [float(np.linalg.norm(np.asarray(f.center_m) - position)) for f in findings]
    k = int(np.argmin(d))
    return findings[k], d[k]


@pytest.fixture(scope="module")
def case() -> RoomCase:
    return machine_room_case()


@pytest.fixture(scope="module")
def result(case: RoomCase) -> FusionResult:
    return fuse(
        case.points, thermal=case.thermal, acoustic=case.acoustic, acoustic_views=case.views
    )


def test_three_confident_alarms_with_the_right_modalities(
    case: RoomCase, result: FusionResult
) -> None:
    confident = [f for f in result.findings if f.level == "alarm" and not f.low_confidence]
    assert len(confident) == 3
    for truth in case.expected("alarm"):
        found, dist = _nearest(confident, truth["position_m"])
        assert dist <= 0.3, (truth["id"], found.center_m)
        assert sorted(found.modalities) == sorted(truth["modalities"]), truth["id"]
    board = _nearest(confident, case.expected("alarm")[0]["position_m"])[0]
    assert board.stat("thermal").peak > 60.0 and board.stat("acoustic").peak > 50.0
    assert board.stat("acoustic").source is not None
    # the hot, leaking board is one finding holding both alarms: green on the map
    common = result.fields["common_alarm"].astype(bool)
    assert common.any()
    assert set(result.fields["finding_id"][common].tolist()) == {board.id}


def test_the_display_is_a_warning_and_not_an_alarm(case: RoomCase, result: FusionResult) -> None:
    (display,) = case.expected("warning")
    alarms = [f for f in result.findings if f.level == "alarm"]
    assert _nearest(alarms, display["position_m"])[1] > 0.5
    warnings = [f for f in result.findings if f.level == "warning"]
    warning, dist = _nearest(warnings, display["position_m"])
    assert dist <= 0.3
    assert warning.modalities == ("thermal",)
    assert warning.contrast_c is not None and warning.contrast_c >= 10.0
    assert 35.0 <= warning.stat("thermal").peak < 50.0


def test_the_floor_reflection_is_a_reflection(case: RoomCase, result: FusionResult) -> None:
    (truth,) = case.expected("reflection")
    assert len(result.reflections) == 1
    (reflection,) = result.reflections
    assert np.linalg.norm(np.asarray(reflection.position_m) - truth["position_m"]) <= 0.3
    assert reflection.plane_normal is not None and reflection.plane_normal[2] > 0.99
    assert reflection.mirrored_position_m is not None
    assert (
        np.linalg.norm(
            np.asarray(reflection.mirrored_position_m) - truth["values"]["source_position_m"]
        )
        <= 0.3
    )
    board = next(
        f for f in result.findings if "acoustic" in f.modalities and len(f.modalities) == 2
    )
    assert reflection.finding_id == board.id
    assert reflection.points_removed > 50
    # its alarm points were on the floor and are out of every finding
    removed = result.fields["acoustic_reflection"].astype(bool)
    assert np.all(case.points[removed, 2] < 0.05)
    assert not np.any(result.fields["finding_id"][removed] > 0)
    assert len(result.sources) == 2  # the leak and the suction cup, not the mirror image


def test_without_the_reflection_analysis_the_floor_raises_a_false_alarm(case: RoomCase) -> None:
    config = FusionConfig.model_validate({"reflections": {"enabled": False}})
    plain = fuse(
        case.points,
        thermal=case.thermal,
        acoustic=case.acoustic,
        acoustic_views=case.views,
        config=config,
    )
    on_floor = [
        f
        for f in plain.findings
        if f.level == "alarm" and f.modalities == ("acoustic",) and f.center_m[2] < 0.1
    ]
    assert on_floor and not plain.reflections


def test_the_map_fields_go_into_map_ply(
    case: RoomCase, result: FusionResult, tmp_path: Any
) -> None:
    from anomap.core.pointcloud import PointCloud
    from anomap.io.pointcloud import read_point_cloud, write_point_cloud

    path = tmp_path / "map.ply"
    write_point_cloud(path, PointCloud(case.points, result.fields))
    back = read_point_cloud(path)
    assert set(result.fields) <= set(back.fields)
    np.testing.assert_array_equal(back.fields["rgb"], result.fields["rgb"])
    np.testing.assert_array_equal(back.fields["finding_id"], result.fields["finding_id"])
    rgb = result.fields["rgb"]
    hot = result.fields["thermal_alarm"].astype(bool)
    assert np.all(rgb[hot, 0] == 255)  # red saturates at the thermal alarm
    green = rgb[:, 1] == 255
    np.testing.assert_array_equal(green, result.fields["common_alarm"].astype(bool))
