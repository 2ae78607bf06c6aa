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
