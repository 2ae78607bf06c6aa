"""Finding thumbnails: the peak's frame, colour-mapped, with the finding outlined."""

from __future__ import annotations

import numpy as np

from anomap.core.camera import PinholeCamera
from anomap.report.thumbnails import colour_map, finding_thumbnail


def _camera() -> PinholeCamera:
    return PinholeCamera.from_fov(64, 48, hfov_deg=60.0, vfov_deg=45.0)


def test_colour_map_nan_is_black() -> None:
    v = np.array([[np.nan, 20.0], [50.0, 80.0]])
    rgb = colour_map(v, (20.0, 80.0), modality="thermal")
    assert rgb.shape == (2, 2, 3) and tuple(rgb[0, 0]) == (0, 0, 0)
    assert rgb[1, 1].sum() > rgb[0, 1].sum()  # hot is bright in inferno


def test_thumbnail_outlines_the_points_where_the_camera_sees_them() -> None:
    cam = _camera()
    values = np.full((48, 64), 22.0)
    T_cam_map = np.eye(4)  # the map is the camera's optical frame
    pts = np.array([[x, y, 3.0] for x in (-0.2, 0.2) for y in (-0.2, 0.2)])
    corners = np.array([[x, y, z] for x in (-0.3, 0.3) for y in (-0.3, 0.3) for z in (2.9, 3.1)])
    img = finding_thumbnail(
        values,
        cam,
        T_cam_map,
        pts,
        box_corners_map=corners,
        value_range=(15.0, 80.0),
        modality="thermal",
        label="#1",
        width_px=320,
    )
    assert img.shape == (240, 320, 3)
    green = (img[:, :, 1] > 200) & (img[:, :, 0] < 60) & (img[:, :, 2] < 60)
    rows, cols = np.nonzero(green)
    assert rows.size > 0
    assert abs(cols.mean() - 160) < 20 and abs(rows.mean() - 120) < 20  # centred, as the points
    # behind the camera nothing is drawn and nothing fails
    behind = finding_thumbnail(
        values, cam, T_cam_map, -pts, value_range=(15.0, 80.0), modality="acoustic"
    )
    assert behind.shape == (240, 320, 3)
