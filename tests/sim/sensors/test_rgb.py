"""RGB camera: lamp shading, auto-exposure, patch colours, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np

from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import Scene, SurfacePatch
from anomap.sim.sensors.rgb import L515_RGB, render_rgb

from .conftest import R_MAP_CAM_PLUS_X, ROOM_ID, make_scene, pose

SMALL = dataclasses.replace(L515_RGB, width=192, height=108)
T_CAM = pose(R_MAP_CAM_PLUS_X, (0.0, -1.5, 1.5))  # facing the hot-spot side of the +x wall


def test_frame_shape_exposure_and_truth(raycaster: SceneRaycaster, scene: Scene) -> None:
    img = render_rgb(raycaster, scene, SMALL.camera(), T_CAM, SMALL, np.random.default_rng(0))
    assert img.rgb.shape == (108, 192, 3) and img.rgb.dtype == np.uint8
    assert img.instance_id.shape == (108, 192) and img.reflectance.dtype == np.float32
    # auto-exposure puts the 95th luminance percentile near the target (gamma-encoded)
    luma = img.rgb.astype(float) @ np.array([0.2126, 0.7152, 0.0722])
    assert abs(np.percentile(luma, 95) - 255 * SMALL.ae_target ** (1 / SMALL.gamma)) < 15
    assert img.gain > 0
    # the lamp is at the camera: the wall straight ahead is brighter than the far corners
    assert luma[54, 96] > luma[5, 5] + 20


def test_patch_colour_and_lamp_falloff() -> None:
    red = SurfacePatch(ROOM_ID, "disk", center=(4.0, -1.5, 1.5), radius_m=0.5, rgb=(1.0, 0.0, 0.0))
    scene = make_scene(patches=(red,))
    rc = SceneRaycaster(scene)
    fixed = dataclasses.replace(SMALL, auto_exposure=False, gain=4.0)
    near = render_rgb(rc, scene, SMALL.camera(), T_CAM, fixed, np.random.default_rng(1))
    centre = near.rgb[54, 96].astype(int)
    assert centre[0] > 100 and centre[1] < 30 and centre[2] < 30  # read noise lifts the blacks
    far_pose = T_CAM.copy()
    far_pose[0, 3] = -3.0
    far = render_rgb(rc, scene, SMALL.camera(), far_pose, fixed, np.random.default_rng(1))
    # 4 m → 7 m: 1/r² darker at the same gain (gamma-encoded ratio ≈ (16/49)^(1/2.2))
    ratio = far.rgb[54, 96, 0] / near.rgb[54, 96, 0]
    assert abs(ratio - (16 / 49) ** (1 / 2.2)) < 0.05


def test_same_seed_same_frame(raycaster: SceneRaycaster, scene: Scene) -> None:
    a = render_rgb(raycaster, scene, SMALL.camera(), T_CAM, SMALL, np.random.default_rng(4))
    b = render_rgb(raycaster, scene, SMALL.camera(), T_CAM, SMALL, np.random.default_rng(4))
    np.testing.assert_array_equal(a.rgb, b.rgb)


def test_a_still_camera_keeps_its_exposure_and_draws_new_noise(
    raycaster: SceneRaycaster, scene: Scene
) -> None:
    a = render_rgb(raycaster, scene, SMALL.camera(), T_CAM, SMALL, np.random.default_rng(4))
    b = render_rgb(raycaster, scene, SMALL.camera(), T_CAM, SMALL, np.random.default_rng(5))
    assert a.gain == b.gain and (a.rgb != b.rgb).any()  # same exposure, new noise
    np.testing.assert_array_equal(a.reflectance, b.reflectance)
