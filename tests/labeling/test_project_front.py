"""The projection culls the points behind a pinhole camera: the same pixels as projecting all."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.core.camera import PinholeCamera
from anomap.labeling.project import _project_front


@pytest.mark.parametrize(
    "camera",
    [
        PinholeCamera(64, 48, 50.0, 50.0, 32.0, 24.0),
        PinholeCamera(64, 48, 50.0, 50.0, 32.0, 24.0, "plumb_bob", (-0.2, 0.05, 0.001, 0.0, 0.0)),
        PinholeCamera(64, 48, 30.0, 30.0, 32.0, 24.0, "equidistant", (0.01, 0.0, 0.0, 0.0)),
    ],
)
def test_front_projection_is_the_full_projection(camera: PinholeCamera) -> None:
    rng = np.random.default_rng(5)
    points = rng.normal(0.0, 3.0, (5000, 3))
    points[:10, 2] = 0.0  # on the lens plane
    expected, _ = camera.project(points)
    got = _project_front(camera, points[:, 0], points[:, 1], points[:, 2])
    np.testing.assert_array_equal(got, expected)
