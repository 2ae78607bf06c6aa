"""The facade scene (IR-SfM): layout, thermal defects of known outline, truth records."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.sim.scene import Scene, SceneObject
from anomap.sim.scenes import facade

SENSOR_KEYS = {
    "lidar_vlp16",
    "lidar_os1_32",
    "rgb",
    "depth_l515",
    "thermal_lepton",
    "thermal_a70",
    "thermal_640x512",
    "acoustic",
    "imu",
    "env",
}
PLATFORMS = {"ground_route", "drone_lawnmower", "handheld_walk", "stop_and_capture"}
ALL_FAULTS = ("water_infiltration", "missing_insulation", "reduced_thickness")


@pytest.fixture(scope="module")
def base() -> Scene:
    return facade.build(seed=3)


@pytest.fixture(scope="module")
def faulted() -> Scene:
    return facade.build(seed=3, faults=ALL_FAULTS, state=2)


def _same_objects(a: Scene, b: Scene) -> None:
    assert [o.instance_id for o in a.objects] == [o.instance_id for o in b.objects]
    for oa, ob in zip(a.objects, b.objects, strict=True):
        assert (oa.name, oa.label, oa.material) == (ob.name, ob.label, ob.material)
        np.testing.assert_array_equal(oa.vertices, ob.vertices)
        np.testing.assert_array_equal(oa.triangles, ob.triangles)


def _geometry(scene: Scene) -> list[tuple[object, ...]]:
    """What of each Defect depends on the site only (its ``delta_t_c`` follows the state)."""
    return [(d.defect_id, d.kind, d.object_id, d.outline, d.area_m2) for d in scene.defects]


def _distance_to(obj: SceneObject, points: np.ndarray) -> np.ndarray:
    import open3d as o3d

    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(
        o3d.core.Tensor(obj.vertices.astype(np.float32)),
        o3d.core.Tensor(obj.triangles.astype(np.uint32)),
    )
    q = o3d.core.Tensor(np.asarray(points, dtype=np.float32))
    return rs.compute_distance(q).numpy()


def _inside(poly2: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Crossing-number test of points q (N, 2) in polygon poly2 (K, 2)."""
    inside = np.zeros(len(q), dtype=bool)
    for a, b in zip(poly2, np.roll(poly2, -1, axis=0), strict=True):
        crosses = (a[1] > q[:, 1]) != (b[1] > q[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = a[0] + (q[:, 1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
        inside ^= crosses & (q[:, 0] < x_at)
    return inside


def _wall_coords(scene: Scene, wall: str, pts: np.ndarray) -> np.ndarray:
    w = scene.metadata["walls"][wall]
    rel = np.asarray(pts) - np.asarray(w["origin_m"])
    return np.stack([rel @ np.asarray(w["u"]), rel[:, 2]], axis=1)


def _shoelace(p2: np.ndarray) -> float:
    x, y = p2[:, 0], p2[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_interface() -> None:
    assert facade.NAME == "facade"
    assert facade.FAULT_KINDS == ALL_FAULTS
    assert facade.DEFAULT_PLATFORM in PLATFORMS
    assert set(facade.DEFAULT_SENSORS) <= SENSOR_KEYS
    assert "thermal_640x512" in facade.DEFAULT_SENSORS
    p = facade.FacadeParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.n_storeys = 4  # type: ignore[misc]


def test_deterministic(faulted: Scene) -> None:
    again = facade.build(seed=3, faults=ALL_FAULTS, state=2)
    _same_objects(faulted, again)
    assert faulted.patches == again.patches
    assert faulted.defects == again.defects
    assert faulted.faults == again.faults
    assert faulted.metadata == again.metadata
    other = facade.build(seed=4)
    assert other.metadata["building"]["size_m"] != faulted.metadata["building"]["size_m"]


def test_layout_depends_only_on_seed(base: Scene) -> None:
    later = facade.build(seed=3, state=5)
    _same_objects(base, later)
    assert _geometry(base) == _geometry(later)
    assert [pa.polygon for pa in base.patches] == [pa.polygon for pa in later.patches]
    assert later.ambient_temperature_c != base.ambient_temperature_c
    assert abs(later.ambient_temperature_c - base.ambient_temperature_c) <= 2.0


def test_baseline_defects_are_the_seeds_table_2(base: Scene) -> None:
    # IR-SfM Table 2 (300, 100, 9, 100 cm²) on the scaled building, storeys of Sec. 3.1
    got = [(d.kind, round(d.area_m2 or 0, 9), d.extra["storey"]) for d in base.defects]
    assert got == [
        ("water_infiltration", 3.0, 2),
        ("missing_insulation", 1.0, 1),
        ("missing_insulation", 0.09, 1),
        ("reduced_thickness", 1.0, 0),
    ]
    assert base.faults == ()
    assert all(d.extra["baseline"] and d.extra["wall"] == "A" for d in base.defects)
    wall_a = base.metadata["walls"]["A"]["instance_id"]
    assert {d.object_id for d in base.defects} == {wall_a}


def test_each_fault_adds_exactly_its_defect(base: Scene) -> None:
    for kind in ALL_FAULTS:
        scene = facade.build(seed=3, faults=[kind], state=1)
        assert _geometry(scene)[: len(base.defects)] == _geometry(base)
        (new,) = scene.defects[len(base.defects) :]
        (truth,) = scene.faults
        assert new.kind == truth.kind == kind
        assert truth.object_id == new.object_id
        assert truth.params["defect_id"] == new.defect_id
        assert not new.extra["baseline"] and new.extra["fault_id"] == truth.fault_id
        # the patch is the outline, its area the shoelace area in the wall's plane
        (patch,) = [pa for pa in scene.patches if pa.polygon == new.outline]
        assert patch.label == kind and patch.object_id == new.object_id
        coords = _wall_coords(scene, new.extra["wall"], np.asarray(new.outline))
        assert _shoelace(coords) > 0  # counter-clockwise seen from outside
        assert new.area_m2 == pytest.approx(_shoelace(coords), rel=1e-9)
        assert new.area_m2 == pytest.approx(truth.params["area_m2"])
        lo, hi = (np.array(facade.FacadeParams().fault_area_range_m2) * 100).tolist()
        assert 0.5 * lo <= new.area_m2 <= hi * 1.0001
        assert patch.delta_t_c == pytest.approx(scene.metadata["thermal"]["delta_t_c"][kind])


def test_thermal_contrasts_follow_the_seed(base: Scene) -> None:
    dt = base.metadata["thermal"]["delta_t_c"]
    # warmer outside where heat leaks (IR-SfM Sec. 3.2, 4.1-4.3); biggest where none is left
    assert dt["missing_insulation"] > dt["water_infiltration"] > dt["reduced_thickness"] > 0
    assert dt["reduced_thickness"] > 0.5 and dt["missing_insulation"] < 5.0
    by_label = {pa.label: pa for pa in base.patches}
    assert by_label["thermal_bridge"].delta_t_c > 0 and by_label["heater_shadow"].delta_t_c > 0
    for d in base.defects:
        (patch,) = [pa for pa in base.patches if pa.polygon == d.outline]
        assert patch.rgb is None  # subsurface: invisible in visible light
        assert patch.edge_m == pytest.approx(facade.FacadeParams().defect_edge_m)
    walls = [o for o in base.objects if o.label == "wall"]
    glass = [o for o in base.objects if o.label == "window"]
    assert all(0.9 <= o.material.emissivity <= 0.95 for o in walls)
    assert min(g.temperature_c for g in glass) > max(w.temperature_c for w in walls)
    assert walls[0].material.texture != "none"


def test_defects_lie_on_the_wall(faulted: Scene) -> None:
    rng = np.random.default_rng(0)
    for d in faulted.defects:
        obj = faulted.object(d.object_id)
        outline = np.asarray(d.outline)
        assert _distance_to(obj, outline).max() < 1e-3
        # the whole inside is wall (no window in it): sample points inside the outline
        coords = _wall_coords(faulted, d.extra["wall"], outline)
        lo, hi = coords.min(axis=0), coords.max(axis=0)
        q = lo + (hi - lo) * rng.random((400, 2))
        q = q[_inside(coords, q)]
        w = faulted.metadata["walls"][d.extra["wall"]]
        pts = np.asarray(w["origin_m"]) + q[:, :1] * np.asarray(w["u"]) + q[:, 1:] * [0, 0, 1.0]
        assert len(pts) > 20 and _distance_to(obj, pts).max() < 1e-3


def test_defects_do_not_overlap_each_other_or_windows(faulted: Scene) -> None:
    boxes = []
    for d in faulted.defects:
        c = _wall_coords(faulted, d.extra["wall"], np.asarray(d.outline))
        boxes.append((d.extra["wall"], *c.min(axis=0), *c.max(axis=0)))
    for i, a in enumerate(boxes):
        windows = faulted.metadata["walls"][a[0]]["windows"]
        for s0, s1, z0, z1 in windows:
            assert a[3] <= s0 or a[1] >= s1 or a[4] <= z0 or a[2] >= z1
        for b in boxes[i + 1 :]:
            if a[0] == b[0]:
                assert a[3] <= b[1] or b[3] <= a[1] or a[4] <= b[2] or b[4] <= a[2]


def test_meshes_are_clean(faulted: Scene) -> None:
    total = 0
    for o in faulted.objects:
        v, f = o.vertices, o.triangles
        assert v.dtype == np.float64 and f.dtype == np.int32
        assert f.min() >= 0 and f.max() < len(v)
        area = 0.5 * np.linalg.norm(
            np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1
        )
        assert area.min() > 1e-8, o.name
        total += len(f)
        if o.label in ("roof", "window_frame"):  # closed boxes: positive signed volume
            a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
            assert np.einsum("ij,ij->i", a, np.cross(b, c)).sum() > 0, o.name
    assert total <= 200_000
    assert len({o.instance_id for o in faulted.objects}) == len(faulted.objects)
    labels = {o.label for o in faulted.objects}
    assert {"wall", "window", "window_frame", "plinth", "roof", "ground"} <= labels


def test_surfaces_seen_from_the_route_face_it(faulted: Scene) -> None:
    import open3d as o3d

    rs = o3d.t.geometry.RaycastingScene()
    for o in faulted.objects:
        rs.add_triangles(
            o3d.core.Tensor(o.vertices.astype(np.float32)),
            o3d.core.Tensor(o.triangles.astype(np.uint32)),
        )
    wp = facade.route_waypoints(faulted)
    eyes = wp[:: max(1, len(wp) // 6)] + np.array(
        [0, 0, faulted.metadata["route"]["camera_height_m"]]
    )
    rng = np.random.default_rng(1)
    d = rng.normal(size=(len(eyes), 3000, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    rays = np.concatenate([np.repeat(eyes[:, None], 3000, axis=1), d], axis=2).reshape(-1, 6)
    ans = rs.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))
    hit = np.isfinite(ans["t_hit"].numpy())
    cos = np.einsum("ij,ij->i", ans["primitive_normals"].numpy(), rays[:, 3:])[hit]
    assert hit.sum() > 5000
    assert (cos < 0).mean() > 0.999


def test_route(base: Scene) -> None:
    wp = facade.route_waypoints(base)
    assert wp.ndim == 2 and wp.shape[1] == 3 and len(wp) > 10
    assert np.all(wp[:, 2] == 0.0)
    d = base.metadata["route"]["standoff_m"]
    wa, wb, _ = base.metadata["building"]["size_m"]
    # outside the footprint, at the standoff from the nearest of walls A and B
    dist = np.minimum(np.hypot(np.maximum(-wp[:, 0], 0), np.maximum(-wp[:, 1], 0)), 1e9)
    assert np.allclose(dist, d, atol=0.05)
    steps = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    assert steps.max() <= facade.FacadeParams().route_spacing_m + 1e-9
    (lo, hi) = base.bounds_m
    assert np.all(wp >= np.asarray(lo) - 1e-9) and np.all(wp <= np.asarray(hi) + 1e-9)
    assert wa > 0 and wb > 0


def test_bad_input() -> None:
    with pytest.raises(InputError, match="fault kind"):
        facade.build(faults=["spall"])
    with pytest.raises(InputError, match="unknown parameter"):
        facade.build(params={"storeys": 3})


def test_params_as_mapping_and_many_faults() -> None:
    scene = facade.build(seed=1, params={"front_length_range_m": [12.0, 12.0]})
    assert scene.metadata["building"]["size_m"][0] == 12.0
    many = facade.build(seed=1, faults=ALL_FAULTS * 3)
    assert len(many.faults) == 9 and len(many.defects) == 13
    assert [t.fault_id for t in many.faults] == list(range(1, 10))
