"""Depth camera: z-depth, back-projection onto the labelled object, range limits, drop-outs."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from anomap.core.transforms import transform_points
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import Material, Scene
from anomap.sim.sensors.depth import L515, render_depth

from .conftest import CABINET_ID, R_MAP_CAM_PLUS_X, ROOM_ID, pose

T_CAM = pose(R_MAP_CAM_PLUS_X, (0.3, 0.0, 1.2))  # 3.7 m from the +x wall, cabinet in view
SMALL = dataclasses.replace(L515, width=160, height=120)


def _pixels(w: int, h: int) -> np.ndarray:
    return np.stack(np.meshgrid(np.arange(float(w)), np.arange(float(h))), -1).reshape(-1, 2)


def test_depth_pixels_back_project_onto_their_objects(
    raycaster: SceneRaycaster, scene: Scene, distance_to_object: Callable[..., np.ndarray]
) -> None:
    camera = SMALL.camera()
    img = render_depth(raycaster, scene, camera, T_CAM, SMALL, np.random.default_rng(0))
    assert img.depth_m.dtype == np.float32 and img.depth_m.shape == (120, 160)
    rays, _ = camera.unproject(_pixels(160, 120))
    depth = img.depth_m.reshape(-1).astype(np.float64)
    ok = np.isfinite(depth)
    assert ok.mean() > 0.5
    p_cam = rays[ok] * (depth[ok] / rays[ok, 2])[:, None]
    p_map = transform_points(T_CAM, p_cam)
    ids = img.instance_id.reshape(-1)[ok]
    assert set(np.unique(ids)) == {ROOM_ID, CABINET_ID}
    d = distance_to_object(ids, p_map)
    sigma = SMALL.sigma_m(img.range_true_m.reshape(-1)[ok])
    assert np.all(d <= 3 * sigma + 1e-5)
    # depth is z in the optical frame, not the range along the ray
    np.testing.assert_allclose(
        img.depth_true_m.reshape(-1), img.range_true_m.reshape(-1) * rays[:, 2]
    )
    r = img.range_true_m.reshape(-1)[ok]
    assert np.all((r >= SMALL.range_min_m) & (r <= SMALL.range_max_m))


def test_beyond_range_oblique_and_dark_surfaces_drop_out(
    raycaster: SceneRaycaster, scene: Scene
) -> None:
    far = pose(R_MAP_CAM_PLUS_X, (-3.5, 2.5, 1.2))  # the +x wall is 7.5 m away
    img = render_depth(raycaster, scene, SMALL.camera(), far, SMALL, np.random.default_rng(1))
    seen = np.isfinite(img.depth_m)
    assert np.all(img.range_true_m[seen] <= 4.0) and not seen[60, 80]
    # grazing pixels (incidence cos < 0.2) never return
    rays, _ = SMALL.camera().unproject(_pixels(160, 120))
    dirs = rays @ far[:3, :3].T
    hits = raycaster.cast(far[:3, 3], dirs)
    cos = np.abs(np.einsum("ij,ij->i", hits.normal, dirs)).reshape(120, 160)
    grazing = (cos < 0.2) & (img.range_true_m < 4.0)
    assert grazing.any() and not seen[grazing].any()
    # a fully absorbing cabinet returns nothing, though the mask still sees it
    cab = dataclasses.replace(
        scene.object(CABINET_ID), material=Material("black", depth_dropout=1.0)
    )
    dark = dataclasses.replace(scene, objects=(scene.object(ROOM_ID), cab))
    img2 = render_depth(
        SceneRaycaster(dark), dark, SMALL.camera(), T_CAM, SMALL, np.random.default_rng(1)
    )
    on_cab = img2.instance_id == CABINET_ID
    assert on_cab.sum() > 100 and np.isnan(img2.depth_m[on_cab]).all()


def test_same_seed_same_depth(raycaster: SceneRaycaster, scene: Scene) -> None:
    a = render_depth(raycaster, scene, SMALL.camera(), T_CAM, SMALL, np.random.default_rng(3))
    b = render_depth(raycaster, scene, SMALL.camera(), T_CAM, SMALL, np.random.default_rng(3))
    np.testing.assert_array_equal(a.depth_m, b.depth_m)
