"""Per-view change maps (anomap.change.reproject): reprojection round trips and simulated
changes of known size measured at that size."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.change.config import FeatureConfig
from anomap.change.reproject import (
    ViewGrid,
    _fill_depth,
    _fill_planes,
    cold_patch_excess,
    history_floor,
    object_planes,
    planes_in_camera,
    reproject_view,
    splat,
    view_changes,
    view_grid,
)
from anomap.core.transforms import transform_points

# the L515's depth camera (640 x 480, 70 degrees across): a 3 cm patch at 2 m holds ~10
# pixels of the stride-2 view grid, as in the plenum
W, H = 640, 480
K = np.array([[457.0, 0.0, (W - 1) / 2], [0.0, 457.0, (H - 1) / 2], [0.0, 0.0, 1.0]])


def _rays() -> np.ndarray:
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    x = (u - K[0, 2]) / K[0, 0]
    y = (v - K[1, 2]) / K[1, 1]
    return np.stack([x, y, np.ones_like(x)], axis=-1).reshape(-1, 3)


def _wall(
    *,
    shift_x_m: float = 0.0,
    patch_c: float = 0.0,
    box_m: float = 0.0,
    warm_from_x_m: float | None = None,
    seed: int = 0,
) -> ViewGrid:
    """A wall at z = 2 m (id 1, 22 °C plus pixel noise), the camera shifted by ``shift_x_m``
    along x; ``patch_c``: a 10 cm square at (0.2, 0, 2) that much colder; ``box_m``: a
    foreign box of that side 20 cm in front of the wall at (-0.3, 0) (id 2);
    ``warm_from_x_m``: the wall 3 °C warmer from there on (a heated band; where its edge lands
    depends on the thermal camera's registration)."""
    rng = np.random.default_rng(seed)
    rays = _rays()
    depth = np.full(H * W, 2.0)
    x = rays[:, 0] * 2.0 + shift_x_m
    y = rays[:, 1] * 2.0
    thermal = 22.0 + rng.normal(0, 0.02, H * W)
    inside = (np.abs(x - 0.2) < 0.05) & (np.abs(y) < 0.05)
    thermal[inside] += patch_c
    if warm_from_x_m is not None:
        thermal[x >= warm_from_x_m] += 3.0
    mask = np.ones(H * W, dtype=np.int32)
    if box_m > 0:
        xb = rays[:, 0] * 1.8 + shift_x_m
        yb = rays[:, 1] * 1.8
        on_box = (np.abs(xb + 0.3) < box_m / 2) & (np.abs(yb) < box_m / 2)
        depth[on_box] = 1.8
        mask[on_box] = 0  # too small for the segmenter: no instance of its own
    T = np.eye(4)
    T[0, 3] = shift_x_m
    return view_grid(
        depth.reshape(H, W).astype(np.float32),
        thermal.reshape(H, W).astype(np.float32),
        mask.reshape(H, W),
        rays,
        K,
        T,
        stride=2,
    )


def test_splat_reprojects_a_view_onto_itself() -> None:
    g = _wall()
    d, t, _ = reproject_view(g, g, np.eye(4))
    assert np.nanmax(np.abs(d - g.depth_m)) < 1e-9
    ok = np.isfinite(t) & np.isfinite(g.thermal_c)
    assert ok.mean() > 0.95
    assert np.allclose(t[ok], g.thermal_c[ok])


def test_splat_keeps_the_nearest_point() -> None:
    pts = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 1.0]])
    d, v = splat(
        pts, np.array([5.0, 7.0]), np.array([[10.0, 0, 2], [0, 10.0, 2], [0, 0, 1]]), (4, 4)
    )
    assert d[2, 2] == 1.0
    assert v[2, 2] == 7.0


def test_reprojection_between_shifted_views_agrees() -> None:
    # the same wall seen from 5 cm apart: reprojected depth equals the test's own
    test, base = _wall(), _wall(shift_x_m=0.05, seed=1)
    d, _, _ = reproject_view(test, base, np.eye(4))
    ok = np.isfinite(d)
    assert ok.mean() > 0.8
    assert np.max(np.abs(d[ok] - 2.0)) < 1e-6


def test_a_cold_patch_is_measured_at_its_contrast() -> None:
    bases = [[_wall(shift_x_m=s, seed=i)] for i, s in enumerate((0.02, -0.03, 0.01))]
    T = [np.eye(4)] * 3
    normal = view_changes([_wall(seed=9)], bases, T)
    wet = view_changes([_wall(patch_c=-1.5, seed=9)], bases, T)
    assert normal.cold_patch_c > -0.1
    # 3 cm patches inside the 10 cm square: the full contrast
    assert -1.7 < wet.cold_patch_c < -1.3
    assert normal.near_area_m2 == 0.0


def test_a_foreign_object_is_measured_at_its_area() -> None:
    bases = [[_wall(shift_x_m=s, seed=i)] for i, s in enumerate((0.02, -0.03, 0.01))]
    T = [np.eye(4)] * 3
    vc = view_changes([_wall(box_m=0.12, seed=9)], bases, T)
    # the box's face: 12 x 12 cm = 0.0144 m² (± a pixel rim of the 2 x 2 opening)
    assert 0.010 < vc.near_area_m2 < 0.017
    assert vc.far_area_m2 < 0.002


def test_history_floor_cancels_what_the_baselines_show_among_themselves() -> None:
    floor = history_floor([{1: -0.8, 2: -0.1}, {1: -1.0}])
    assert floor == {1: -1.0, 2: -0.1}
    # as cold as the history: nothing; colder than it: the excess
    assert cold_patch_excess({1: -0.9, 2: -0.1}, floor) == 0.0
    assert cold_patch_excess({1: -0.9, 2: -1.6, 3: -0.2}, floor) == pytest.approx(-1.5)


def test_a_thermal_edge_registered_a_pixel_or_two_off_is_no_cold_patch() -> None:
    # every baseline puts the warm band's edge 1.5 cm (2 view pixels at 2 m) left of the
    # test's: compared pixel by pixel, that strip of the test reads 3 °C colder than all
    bases = [[_wall(shift_x_m=s, warm_from_x_m=0.3, seed=i)] for i, s in enumerate((0.02, 0.0))]
    test = [_wall(warm_from_x_m=0.315, seed=9)]
    T = [np.eye(4)] * 2
    assert view_changes(test, bases, T, FeatureConfig(view_shift_px=0)).cold_patch_c < -1.0
    assert view_changes(test, bases, T).cold_patch_c > -0.15
    # a real cold patch next to the same edge is still measured
    wet = [_wall(warm_from_x_m=0.315, patch_c=-1.5, seed=9)]
    assert view_changes(wet, bases, T).cold_patch_c < -1.2


def test_a_cold_spot_seen_by_one_baseline_only_is_not_judged() -> None:
    # two baselines, one of which does not see the wall's right part: there the test is
    # compared with one baseline only, which outvotes nothing
    bases = [[_wall(seed=1)], [_wall(shift_x_m=-1.3, seed=2)]]
    T = [np.eye(4)] * 2
    wet = view_changes([_wall(patch_c=-1.5, seed=9)], bases, T)
    seen = view_changes([_wall(patch_c=-1.5, seed=9)], [[_wall(seed=1)], [_wall(seed=2)]], T)
    assert seen.cold_patch_c < -1.2
    assert wet.cold_patch_c > -0.15


def test_a_tile_without_returns_is_filled_on_the_ceiling_plane() -> None:
    # a suspended ceiling at z = 2.72 m (map), seen from a camera at the origin looking along
    # +x: tile 1 has points, tile 2 none (too oblique for the depth camera) and takes the
    # ceiling's plane from its class; a pipe (id 3) is not flat and gets no plane
    rng = np.random.default_rng(0)
    tile1 = np.column_stack([rng.uniform(2, 3, 400), rng.uniform(-1, 1, 400), np.full(400, 2.72)])
    a = rng.uniform(0, 2 * np.pi, 400)
    pipe = np.column_stack([rng.uniform(2, 3, 400), 0.05 * np.cos(a), 1.0 + 0.05 * np.sin(a)])
    labels = {1: "ceiling_tile", 2: "ceiling_tile", 3: "pipe"}
    planes = object_planes({1: tile1, 3: pipe}, labels)
    assert set(planes) == {1, 2}
    assert abs(planes[2].normal[2]) == pytest.approx(1.0)
    assert abs(planes[2].offset_m) == pytest.approx(2.72, abs=1e-6)
    # camera optical frame: z along map +x, x along map -y, y along map -z
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    h, w = 60, 80
    rays = _rays().reshape(H, W, 3)[:h, :w].reshape(-1, 3)  # the upper left: looking up
    mask = np.full((h, w), 2, dtype=np.int64)
    mask[:, w // 2 :] = 3
    d = np.full((h, w), np.nan)
    planes_cam = planes_in_camera(planes, T)
    out = _fill_planes(d, mask, rays, np.ones((h, w), bool), planes_cam, max_depth_m=50.0)
    p_map = transform_points(T, rays * out.reshape(-1, 1))
    on_tile = mask.reshape(-1) == 2
    assert np.allclose(p_map[on_tile, 2], 2.72, atol=1e-9)
    assert np.isnan(out.reshape(-1)[~on_tile]).all()
    # beyond the depth range nothing is filled
    near = _fill_planes(d, mask, rays, np.ones((h, w), bool), planes_cam, max_depth_m=1.0)
    assert np.isnan(near).all()


def test_a_hole_takes_the_depth_of_its_own_instance() -> None:
    # the flange (id 1) returns only in its left part; right of it a wall (id 2) 3 m behind
    # returns everywhere. The flange's holes border the wall's returns, yet take the flange's
    h, w = 20, 40
    d = np.full((h, w), np.nan)
    mask = np.ones((h, w), dtype=np.int64)
    mask[:, 30:] = 2
    d[:, :18] = 2.0
    d[:, 30:] = 5.0
    want = np.ones((h, w), dtype=bool)
    same = _fill_depth(d, want, max_px=12, mask=mask)
    assert np.all(same[:, :30] == 2.0)
    anyone = _fill_depth(d, want, max_px=12)  # without ids: whichever return is nearest
    assert np.all(anyone[:, 24:30] == 5.0)
    # no return of its own within reach: the nearest of any instance's, as before
    d[:, 5:18] = np.nan  # id 1 keeps returns in columns 0-4 only
    mixed = _fill_depth(d, want, max_px=12, mask=mask)
    assert np.all(mixed[:, 5:17] == 2.0)  # within 12 px of its own
    assert np.all(mixed[:, 24:30] == 5.0)  # beyond: the wall's, the nearest of any
    # large ids (the geometric segmenter's per-capture strides) work the same
    big = np.where(mask == 1, 300_001, 300_002)
    assert np.array_equal(_fill_depth(d, want, max_px=12, mask=big), mixed, equal_nan=True)
