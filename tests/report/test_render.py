"""Overview renders: orthographic splats of a coloured map, alarms on top, PNG out."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from anomap.errors import InputError
from anomap.report.render import Marker, encode_png, render_view


def _room(n: int = 4000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    floor = np.c_[rng.uniform(0, 10, n), rng.uniform(0, 8, n), np.zeros(n)]
    ceiling = np.c_[rng.uniform(0, 10, n), rng.uniform(0, 8, n), np.full(n, 3.0)]
    wall = np.c_[rng.uniform(0, 10, n), np.zeros(n), rng.uniform(0, 3, n)]
    return np.vstack([floor, ceiling, wall])


def test_top_view_cuts_the_ceiling_away_and_shows_alarms_on_top() -> None:
    p = _room()
    n = p.shape[0]
    rgb = np.full((n, 3), 100, np.uint8)
    p[:3] = [[5.0, 4.0, 0.0]] * 3  # three alarmed floor points under the ceiling
    rgb[:3] = [255, 0, 0]
    hi = np.zeros(n, bool)
    hi[:3] = True
    r = render_view(p, rgb, view="top", highlight=hi, width_px=400)
    assert r.image.dtype == np.uint8 and r.image.shape[1] == 400
    assert 300 < r.image.shape[0] < 400  # 8 m of 10 m, plus margins
    col, row = r.pixel((5.0, 4.0, 0.0))
    assert tuple(r.image[row, col]) == (255, 0, 0)
    # without the highlight the alarm is one of thousands of floor points, still not ceiling
    plain = render_view(p, rgb, view="top", width_px=400)
    assert plain.image[row, col].max() > 24


def test_side_view_and_markers_and_png() -> None:
    p = _room()
    rgb = np.full((p.shape[0], 3), 200, np.uint8)
    r = render_view(
        p,
        rgb,
        view="side",
        markers=(Marker((5.0, 4.0, 1.5), "1"),),
        path_m=np.array([[1.0, 4.0, 0.5], [9.0, 4.0, 0.5]]),
        width_px=300,
    )
    col, row = r.pixel((5.0, 4.0, 1.5))
    assert 0 <= col < 300 and 0 <= row < r.image.shape[0]
    png = encode_png(r.image)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    back = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    assert back.shape == r.image.shape


def test_bad_input_is_an_input_error() -> None:
    with pytest.raises(InputError, match="unknown view"):
        render_view(np.zeros((1, 3)), np.zeros((1, 3), np.uint8), view="front")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="colours"):
        render_view(np.zeros((2, 3)), np.zeros((1, 3), np.uint8))
    empty = render_view(np.zeros((0, 3)), np.zeros((0, 3), np.uint8), width_px=100)
    assert empty.image.shape[1] == 100
