"""Surface evaluation: per-object lookups, patch shapes and profiles, textures, colours."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.sim import geometry, surface
from anomap.sim.scene import Material, Scene, SceneObject, SurfacePatch

WALL = 5  # the x = 0 plane, seen from +x


def _scene(patches: tuple[SurfacePatch, ...] = (), texture: str = "none") -> Scene:
    wall_v, wall_f = geometry.quad((0.0, -2.0, 0.0), (0.0, 4.0, 0.0), (0.0, 0.0, 3.0))
    box_v, box_f = geometry.box((2.0, 0.0, 0.5), (0.5, 0.5, 0.5))
    return Scene(
        "surf",
        (
            SceneObject(
                WALL,
                "wall",
                "wall",
                wall_v,
                wall_f,
                Material(
                    "w",
                    (0.5, 0.4, 0.3),
                    texture=texture,  # type: ignore[arg-type]
                    emissivity=0.9,
                    lidar_reflectivity=0.3,
                    depth_dropout=0.1,
                ),
                20.0,
            ),
            SceneObject(9, "box", "box", box_v, box_f, Material("b", emissivity=0.5), 30.0),
        ),
        patches=patches,
    )


def _wall_points(y: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.stack([np.zeros_like(y), y, z], axis=1)


def test_per_object_lookups_and_misses() -> None:
    s = _scene()
    ids = np.array([5, 9, 0, 4, 5])
    np.testing.assert_array_equal(surface.emissivity(s, ids)[[0, 1, 4]], [0.9, 0.5, 0.9])
    assert np.isnan(surface.emissivity(s, ids)[2:4]).all()
    np.testing.assert_array_equal(surface.lidar_reflectivity(s, ids)[:2], [0.3, 0.5])
    np.testing.assert_array_equal(surface.depth_dropout(s, ids)[:2], [0.1, 0.0])
    np.testing.assert_array_equal(surface.object_temperature_c(s, ids)[:2], [20.0, 30.0])


def test_disk_patch_uniform_and_gaussian() -> None:
    uni = SurfacePatch(WALL, "disk", center=(0.0, 0.0, 1.0), radius_m=0.2, delta_t_c=10.0)
    gau = SurfacePatch(
        WALL, "disk", center=(0.0, 0.0, 1.0), radius_m=0.2, delta_t_c=10.0, profile="gaussian"
    )
    p = _wall_points(np.array([0.0, 0.19, 0.21, 0.1]), np.full(4, 1.0))
    np.testing.assert_array_equal(surface.patch_weight(uni, p), [1, 1, 0, 1])
    np.testing.assert_allclose(
        surface.patch_weight(gau, p), np.exp(-0.5 * (np.array([0, 0.19, 0.21, 0.1]) / 0.1) ** 2)
    )
    s = _scene((uni,))
    t = surface.surface_temperature_c(s, np.full(4, WALL), p)
    np.testing.assert_array_equal(t, [30.0, 30.0, 20.0, 30.0])
    # patches apply only to their own object
    np.testing.assert_array_equal(surface.surface_temperature_c(s, np.full(4, 9), p), 30.0)
    assert surface.in_patch(s, np.full(4, WALL), p).tolist() == [True, True, False, True]


def test_polygon_patch_inside_soft_edge_and_plane_tolerance() -> None:
    # An L-shaped (non-convex) polygon on the wall.
    poly = ((0, 0, 0), (0, 1, 0), (0, 1, 0.5), (0, 0.5, 0.5), (0, 0.5, 1), (0, 0, 1))
    hard = SurfacePatch(WALL, "polygon", polygon=poly, delta_t_c=4.0)
    soft = SurfacePatch(WALL, "polygon", polygon=poly, delta_t_c=4.0, edge_m=0.1)
    p = np.array(
        [
            [0, 0.25, 0.25],
            [0, 0.75, 0.75],
            [0, 0.75, 0.25],
            [0, 0.5, 0.75],
            [0.05, 0.25, 0.25],
            [0, 1.02, 0.25],
        ],
        dtype=float,
    )
    np.testing.assert_array_equal(surface.patch_weight(hard, p), [1, 0, 1, 1, 0, 0])
    w = surface.patch_weight(soft, p)
    assert w[3] == pytest.approx(0.5)  # on the outline: half weight
    assert w[5] == pytest.approx(0.3)  # 2 cm outside a 10 cm ramp
    assert w[0] == 1.0 and w[1] == 0.0


def test_polyline_patch() -> None:
    crack = SurfacePatch(
        WALL,
        "polyline",
        polygon=((0, -1, 1), (0, 0, 1), (0, 0, 2)),
        width_m=0.01,
        rgb=(0.0, 0.0, 0.0),
    )
    p = _wall_points(np.array([-0.5, -0.5, 0.003, 0.2]), np.array([1.004, 1.006, 1.5, 1.5]))
    np.testing.assert_array_equal(surface.patch_weight(crack, p), [1, 0, 1, 0])
    s = _scene((crack,))
    rgb = surface.surface_rgb(s, np.full(4, WALL), p, np.tile([1.0, 0, 0], (4, 1)))
    np.testing.assert_array_equal(rgb[[0, 2]], 0.0)
    np.testing.assert_allclose(rgb[[1, 3]], [[0.5, 0.4, 0.3]] * 2)


@pytest.mark.parametrize(
    "texture", ["concrete", "metal", "painted", "brick", "tile", "checker", "screen"]
)
def test_textures_are_deterministic_bounded_and_vary(texture: str) -> None:
    s = _scene(texture=texture)
    rng = np.random.default_rng(0)
    p = _wall_points(rng.uniform(-2, 2, 4000), rng.uniform(0, 3, 4000))
    n = np.tile([1.0, 0.0, 0.0], (4000, 1))
    ids = np.full(4000, WALL)
    f = surface.texture_factor(s, ids, p, n)
    np.testing.assert_array_equal(f, surface.texture_factor(s, ids, p.copy(), n))
    # the same surface seen from its back shows the same pattern
    np.testing.assert_array_equal(f, surface.texture_factor(s, ids, p, -n))
    c = 0.15
    assert f.min() >= 1 - 2 * c - 1e-12 and f.max() <= 1 + c + 1e-12
    assert f.std() > 0.01
    rgb = surface.surface_rgb(s, ids, p, n)
    np.testing.assert_allclose(rgb, np.clip(np.array([0.5, 0.4, 0.3]) * f[:, None], 0, 1))


def test_no_texture_is_the_albedo_and_misses_are_nan() -> None:
    s = _scene()
    p = _wall_points(np.array([0.3, 0.0]), np.array([1.0, 0.0]))
    rgb = surface.surface_rgb(s, np.array([WALL, 0]), p, np.tile([1.0, 0, 0], (2, 1)))
    np.testing.assert_array_equal(rgb[0], [0.5, 0.4, 0.3])
    assert np.isnan(rgb[1]).all()


def _naive_weight(patch: SurfacePatch, p: np.ndarray) -> np.ndarray:
    """patch_weight written the plain way: every point against every segment / edge."""
    if patch.shape == "polyline":
        line = np.asarray(patch.polygon, dtype=np.float64)
        d = np.full(len(p), np.inf)
        for k in range(len(line) - 1):
            a, b = line[k], line[k + 1]
            d = np.minimum(d, surface._segment_distance(p, a, b))
        if patch.profile == "gaussian":
            return np.asarray(np.exp(-0.5 * (d / (patch.width_m / 4.0)) ** 2))
        return surface._soft_inside(patch.width_m / 2.0 - d, patch.edge_m)
    poly = np.asarray(patch.polygon, dtype=np.float64)
    centre, normal, e1, e2 = surface._polygon_frame(poly)
    rel = p - centre
    q = np.stack([np.einsum("ij,j->i", rel, e1), np.einsum("ij,j->i", rel, e2)], axis=1)
    qp = np.stack([(poly - centre) @ e1, (poly - centre) @ e2], axis=1)
    inside = np.zeros(len(p), dtype=bool)
    dist = np.full(len(p), np.inf)
    for k in range(len(qp)):
        a, b = qp[k], qp[(k + 1) % len(qp)]
        crosses = (a[1] > q[:, 1]) != (b[1] > q[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = a[0] + (q[:, 1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
        inside ^= crosses & (q[:, 0] < x_at)
        dist = np.minimum(dist, surface._segment_distance(q, a, b))
    w = surface._soft_inside(np.where(inside, dist, -dist), patch.edge_m)
    near = (
        np.abs(np.einsum("ij,j->i", rel, normal))
        <= surface.POLYGON_PLANE_TOLERANCE_M + patch.edge_m
    )
    return np.asarray(np.where(near, w, 0.0))


def test_bounded_patch_evaluation_equals_the_plain_one() -> None:
    # Many points (the block lookup engages), a zig-zag crack, a non-convex soft polygon, a
    # gaussian disk and a polyline whose box covers the whole wall; some points off the wall.
    crack = tuple((0.0, -1.5 + 0.25 * k, 1.0 + 0.2 * (k % 2)) for k in range(13))
    poly = ((0.0, -1.0, 0.5), (0.0, 1.0, 0.5), (0.0, 1.0, 2.0), (0.0, 0.0, 1.0), (0.0, -1.0, 2.0))
    patches = (
        SurfacePatch(WALL, "polyline", polygon=crack, width_m=0.02, delta_t_c=3.0, rgb=(0, 0, 0)),
        SurfacePatch(
            WALL, "polyline", polygon=crack[::4], width_m=0.05, profile="gaussian", delta_t_c=-1.0
        ),
        SurfacePatch(WALL, "polygon", polygon=poly, edge_m=0.05, delta_t_c=2.0, rgb=(1, 0, 0)),
        SurfacePatch(WALL, "polygon", polygon=poly[:3], delta_t_c=1.5),
        SurfacePatch(
            WALL, "disk", center=(0.0, 0.5, 1.5), radius_m=0.1, profile="gaussian", delta_t_c=4.0
        ),
        SurfacePatch(9, "disk", center=(1.75, 0.0, 0.5), radius_m=0.2, edge_m=0.02, delta_t_c=5.0),
    )
    s = _scene(patches)
    rng = np.random.default_rng(4)
    n = 20_000
    p = _wall_points(rng.uniform(-2, 2, n), rng.uniform(0, 3, n))
    p[::7, 0] = rng.normal(0, 0.02, len(p[::7]))  # near the wall's plane, both sides
    ids = np.full(n, WALL)
    ids[::5] = 9
    p[::5] = rng.uniform((1.75, -0.25, 0.25), (2.25, 0.25, 0.75), (len(p[::5]), 3))
    p[3] = np.nan  # a NaN point of the wall
    expected_t = surface.object_temperature_c(s, ids)
    hit_any = np.zeros(n, dtype=bool)
    for patch in patches:
        sel = np.flatnonzero(ids == patch.object_id)
        w = surface.patch_weight(patch, p[sel])
        if patch.shape != "disk":
            np.testing.assert_array_equal(w, _naive_weight(patch, p[sel]))
        expected_t[sel] += patch.delta_t_c * w
        hit_any[sel] |= w > 1e-3
    np.testing.assert_array_equal(surface.surface_temperature_c(s, ids, p), expected_t)
    np.testing.assert_array_equal(surface.in_patch(s, ids, p), hit_any)
    assert hit_any.sum() > 500 and np.isnan(expected_t[3])


def _polygon_weight_every_point(patch: SurfacePatch, points: np.ndarray) -> np.ndarray:
    """The polygon weight with every edge tested against every point near the plane (the
    reference for surface's bucketed edges)."""
    centre, normal, e1, e2, q_poly, _ = surface._polygon_geometry(patch)
    out = np.zeros(points.shape[0])
    rel = points - centre
    near = np.flatnonzero(
        np.abs(surface._dot(rel, normal)) <= surface.POLYGON_PLANE_TOLERANCE_M + patch.edge_m
    )
    rel = rel[near]
    qx, qy = surface._dot(rel, e1), surface._dot(rel, e2)
    q = np.stack([qx, qy], axis=1)
    inside = np.zeros(near.size, dtype=bool)
    dist = np.full(near.size, np.inf)
    reach = max(patch.edge_m, 0.0) / 2.0 + surface._margin_m(q_poly)
    k_n = q_poly.shape[0]
    for k in range(k_n):
        a, b = q_poly[k], q_poly[(k + 1) % k_n]
        crosses = np.flatnonzero((a[1] > qy) != (b[1] > qy))
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = a[0] + (qy[crosses] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
        inside[crosses] ^= qx[crosses] < x_at
        lo, hi = np.minimum(a, b) - reach, np.maximum(a, b) + reach
        close = np.flatnonzero((qx >= lo[0]) & (qx <= hi[0]) & (qy >= lo[1]) & (qy <= hi[1]))
        dist[close] = np.minimum(dist[close], surface._segment_distance(q[close], a, b))
    out[near] = surface._soft_inside(np.where(inside, dist, -dist), patch.edge_m)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_polygon_weight_with_bucketed_edges_equals_every_edge_on_every_point(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = int(rng.integers(3, 30))
    ang = np.sort(rng.uniform(0.0, 2.0 * np.pi, k))
    rad = rng.uniform(0.2, 1.0, k)
    poly = np.stack([rad * np.cos(ang), rad * np.sin(ang), 0.003 * rng.normal(size=k)], axis=1)
    if seed % 2:
        poly[:, 1] = np.round(poly[:, 1], 1)  # horizontal edges, vertices level with points
    edge = float(rng.choice([0.0, 0.05, 0.4]))
    patch = SurfacePatch(WALL, "polygon", polygon=tuple(map(tuple, poly)), edge_m=edge)
    p = rng.uniform(-1.5, 1.5, (20000, 3))
    p[:, 2] *= 0.02
    p[:200] = poly[rng.integers(0, k, 200)]  # on the vertices
    p[200:300, 1] = np.round(p[200:300, 1], 1)
    p[300:310] = np.nan
    p[310:320, 1] = np.inf
    np.testing.assert_array_equal(
        surface.patch_weight(patch, p), _polygon_weight_every_point(patch, p)
    )
