"""Acoustic camera: direct peak at the source, reflection at its mirror image, occlusion."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import AcousticSource, Scene
from anomap.sim.sensors.acoustic import (
    SORAMA_L642,
    acoustic_peaks,
    reflector_planes,
    render_acoustic,
)

from .conftest import R_MAP_CAM_PLUS_X, make_scene, pose

T_CAM = pose(R_MAP_CAM_PLUS_X, (0.0, 1.0, 1.2))
QUIET = dataclasses.replace(SORAMA_L642, noise_db=0.0)
SOURCE = np.array([3.0, -1.0, 1.2])  # 1 m in front of the +x wall (x = 4)


def _local_max(img: np.ndarray, uv: np.ndarray) -> bool:
    c, r = (math.floor(x + 0.5) for x in uv)
    win = img[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2]
    return bool(img[r, c] >= win.max() - 1e-6)


def test_reflector_planes_of_a_room(scene: Scene) -> None:
    planes = reflector_planes(scene, labels=("wall",), min_area_m2=1.0)
    assert len(planes) == 6  # the room's faces; the cabinet is not a wall
    assert sorted(round(p.area_m2, 6) for p in planes) == [18.0, 18.0, 24.0, 24.0, 48.0, 48.0]


def test_direct_and_mirror_image_peaks(raycaster: SceneRaycaster, scene: Scene) -> None:
    camera = QUIET.camera()
    img = render_acoustic(raycaster, scene, camera, T_CAM, QUIET, np.random.default_rng(0))
    assert img.spl_db.shape == (48, 64) and img.spl_db.dtype == np.float32
    direct = [p for p in img.peaks if p.kind == "direct"]
    assert len(direct) == 1
    d = direct[0]
    dist = float(np.linalg.norm(SOURCE - T_CAM[:3, 3]))
    assert d.level_db == pytest.approx(80.0 - 20 * math.log10(dist))
    uv, ok = camera.project((np.linalg.inv(T_CAM) @ np.append(SOURCE, 1.0))[None, :3])
    np.testing.assert_allclose(d.uv, uv[0])
    assert ok[0] and _local_max(img.spl_db, d.uv)
    # the +x wall's mirror image of the source: (5, -1, 1.2), 3 dB weaker by the loss
    wall = [
        p for p in img.peaks if p.kind == "reflection" and p.position_map[0] == pytest.approx(5.0)
    ]
    assert len(wall) == 1
    w = wall[0]
    np.testing.assert_allclose(w.position_map, [5.0, -1.0, 1.2])
    np.testing.assert_allclose(w.reflection_point_map[0], 4.0)
    length = float(np.linalg.norm(w.position_map - T_CAM[:3, 3]))
    assert w.level_db == pytest.approx(80.0 - 20 * math.log10(length) - QUIET.reflection_loss_db)
    assert w.in_image and _local_max(img.spl_db, w.uv)
    assert abs(w.uv[0] - d.uv[0]) > 5  # two distinct blobs
    for pk in (d, w):
        c, r = (math.floor(x + 0.5) for x in pk.uv)
        assert img.spl_db[r, c] == pytest.approx(pk.level_db, abs=2.0)
    # far from every peak the image is at the noise floor
    assert img.spl_db.min() == pytest.approx(QUIET.noise_floor_db, abs=0.5)


def test_occluded_source_has_no_direct_peak() -> None:
    # behind the cabinet (x 1.7..2.3, y 0.6..1.4, z 0..1) as seen from the camera
    scene = make_scene(sources=(AcousticSource((3.0, 1.0, 0.5), 80.0),))
    rc = SceneRaycaster(scene)
    peaks = acoustic_peaks(rc, scene, QUIET.camera(), T_CAM, QUIET)
    assert not [p for p in peaks if p.kind == "direct"]
    assert [p for p in peaks if p.kind == "reflection"]  # heard off the ceiling, say


def test_directivity_cone() -> None:
    away = AcousticSource(tuple(SOURCE), 80.0, direction=(1.0, 0.0, 0.0), beam_half_angle_deg=30.0)
    scene = make_scene(sources=(away,))
    peaks = acoustic_peaks(SceneRaycaster(scene), scene, QUIET.camera(), T_CAM, QUIET)
    direct = next(p for p in peaks if p.kind == "direct")
    dist = float(np.linalg.norm(SOURCE - T_CAM[:3, 3]))
    assert direct.level_db == pytest.approx(80.0 - 20 * math.log10(dist) - QUIET.cone_rejection_db)


def test_same_seed_same_image(raycaster: SceneRaycaster, scene: Scene) -> None:
    a = render_acoustic(
        raycaster, scene, SORAMA_L642.camera(), T_CAM, SORAMA_L642, np.random.default_rng(2)
    )
    b = render_acoustic(
        raycaster, scene, SORAMA_L642.camera(), T_CAM, SORAMA_L642, np.random.default_rng(2)
    )
    np.testing.assert_array_equal(a.spl_db, b.spl_db)


def test_source_on_a_wall_is_heard_directly_and_off_the_other_surfaces() -> None:
    leak = AcousticSource((4.0, -1.0, 1.2), 80.0)  # on the +x wall itself
    scene = make_scene(sources=(leak,))
    peaks = acoustic_peaks(SceneRaycaster(scene), scene, QUIET.camera(), T_CAM, QUIET)
    assert [p.kind for p in peaks].count("direct") == 1
    mirrors = {tuple(np.round(p.position_map, 6)) for p in peaks if p.kind == "reflection"}
    # floor, ceiling, the side walls and the far wall mirror it; its own wall does not
    assert mirrors == {
        (4.0, -1.0, -1.2),
        (4.0, -1.0, 4.8),
        (4.0, -5.0, 1.2),
        (4.0, 7.0, 1.2),
        (-12.0, -1.0, 1.2),
    }
