"""Pixel rays: cached per camera model, read-only, equal to a fresh unprojection."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.core.camera import PinholeCamera
from anomap.sim.sensors import _common


def test_pixel_rays_are_cached_per_model_and_read_only() -> None:
    cam = PinholeCamera(64, 48, 50.0, 50.0, 31.5, 23.5, "plumb_bob", (-0.2, 0.05, 0.001, 0.0, 0.0))
    rays, valid = _common.pixel_rays(cam)
    u, v = np.meshgrid(np.arange(64.0), np.arange(48.0))
    fresh, fresh_valid = cam.unproject(np.stack([u.ravel(), v.ravel()], axis=1))
    np.testing.assert_array_equal(rays, fresh)
    np.testing.assert_array_equal(valid, fresh_valid)
    # an equal model (another instance) shares the entry; a different one does not
    same = PinholeCamera(64, 48, 50.0, 50.0, 31.5, 23.5, "plumb_bob", (-0.2, 0.05, 0.001, 0.0))
    assert _common.pixel_rays(same)[0] is rays
    assert _common.pixel_rays(PinholeCamera(64, 48, 51.0, 50.0, 31.5, 23.5))[0] is not rays
    with pytest.raises(ValueError, match="read-only"):
        rays[0, 0] = 1.0


def test_cast_camera_is_a_plain_cast_with_read_only_outputs() -> None:
    from anomap.sim.raycast import SceneRaycaster

    from .conftest import R_MAP_CAM_PLUS_X, make_scene, pose

    rc = SceneRaycaster(make_scene())
    cam = PinholeCamera.from_fov(32, 24, hfov_deg=60.0, vfov_deg=45.0)
    T = pose(R_MAP_CAM_PLUS_X, (0.0, 0.0, 1.5))
    a = _common.cast_camera(rc, cam, T)
    with pytest.raises(ValueError, match="read-only"):
        a.hits.range_m[0] = 1.0
    # what a fresh cast gives, bit for bit
    dirs = _common.rotate(T[:3, :3], np.asarray(_common._camera_rays(cam)[3]))
    fresh = rc.cast(T[:3, 3], dirs, unit=True)
    np.testing.assert_array_equal(a.hits.range_m, fresh.range_m)
    np.testing.assert_array_equal(a.hits.point, fresh.point)


def test_unit_and_unrefined_casts_agree_with_the_plain_cast() -> None:
    from anomap.sim.raycast import SceneRaycaster

    from .conftest import make_scene

    rc = SceneRaycaster(make_scene())
    d = np.random.default_rng(0).normal(size=(5000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:10] = 0.0  # no ray: a miss
    o = np.array([0.2, -0.3, 1.4])
    plain = rc.cast(o, d)
    unit = rc.cast(o, d, unit=True)
    rough = rc.cast(o, d, refine=False)
    np.testing.assert_array_equal(unit.instance_id, plain.instance_id)
    assert (unit.instance_id[:10] == 0).all() and np.isinf(unit.range_m[:10]).all()
    hit = plain.hit
    np.testing.assert_allclose(unit.range_m[hit], plain.range_m[hit], rtol=1e-14)
    # Embree's float32 distances: ~1e-6 relative
    np.testing.assert_allclose(rough.range_m[hit], plain.range_m[hit], rtol=1e-5)
    np.testing.assert_array_equal(rough.normal, plain.normal)
