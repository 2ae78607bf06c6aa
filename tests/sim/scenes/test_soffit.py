"""The soffit scene (Charron et al.): garage and bridge, spalls, cracks, delaminations and their
truth."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.sim.scene import Scene, SceneObject
from anomap.sim.scenes import soffit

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
ALL_FAULTS = ("spall", "crack", "delamination")
BRIDGE = soffit.SoffitParams(structure="bridge")


@pytest.fixture(scope="module")
def garage() -> Scene:
    return soffit.build(seed=5)


@pytest.fixture(scope="module")
def faulted() -> Scene:
    return soffit.build(seed=5, faults=ALL_FAULTS, state=1)


@pytest.fixture(scope="module")
def bridge() -> Scene:
    return soffit.build(seed=5, faults=ALL_FAULTS, state=1, params=BRIDGE)


def _same_objects(a: Scene, b: Scene) -> None:
    assert [(o.instance_id, o.name, o.label) for o in a.objects] == [
        (o.instance_id, o.name, o.label) for o in b.objects
    ]
    for oa, ob in zip(a.objects, b.objects, strict=True):
        np.testing.assert_array_equal(oa.vertices, ob.vertices)
        np.testing.assert_array_equal(oa.triangles, ob.triangles)


def _geometry(scene: Scene) -> list[tuple[object, ...]]:
    return [
        (d.defect_id, d.kind, d.object_id, d.outline, d.area_m2, d.length_m, d.width_m, d.depth_m)
        for d in scene.defects
    ]


def _o3d_scene(objects: list[SceneObject]):  # type: ignore[no-untyped-def]
    import open3d as o3d

    rs = o3d.t.geometry.RaycastingScene()
    for o in objects:
        rs.add_triangles(
            o3d.core.Tensor(o.vertices.astype(np.float32)),
            o3d.core.Tensor(o.triangles.astype(np.uint32)),
        )
    return rs


def _distance_to(obj: SceneObject, points: np.ndarray) -> np.ndarray:
    import open3d as o3d

    q = o3d.core.Tensor(np.asarray(points, dtype=np.float32))
    return _o3d_scene([obj]).compute_distance(q).numpy()


def _cast(scene: Scene, rays: np.ndarray) -> dict[str, np.ndarray]:
    import open3d as o3d

    ans = _o3d_scene(list(scene.objects)).cast_rays(o3d.core.Tensor(rays.astype(np.float32)))
    return {k: v.numpy() for k, v in ans.items()}


def _inside(poly2: np.ndarray, q: np.ndarray) -> np.ndarray:
    inside = np.zeros(len(q), dtype=bool)
    for a, b in zip(poly2, np.roll(poly2, -1, axis=0), strict=True):
        crosses = (a[1] > q[:, 1]) != (b[1] > q[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = a[0] + (q[:, 1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
        inside ^= crosses & (q[:, 0] < x_at)
    return inside


def _shoelace_xy(outline: tuple[tuple[float, float, float], ...]) -> float:
    p = np.asarray(outline)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_interface() -> None:
    assert soffit.NAME == "soffit"
    assert soffit.FAULT_KINDS == ALL_FAULTS
    assert soffit.DEFAULT_PLATFORM in PLATFORMS
    assert set(soffit.DEFAULT_SENSORS) <= SENSOR_KEYS


@pytest.mark.parametrize("params", [None, BRIDGE], ids=["garage", "bridge"])
def test_deterministic_and_layout_independent_of_state(params: soffit.SoffitParams | None) -> None:
    a = soffit.build(seed=2, faults=["spall", "crack"], state=1, params=params)
    b = soffit.build(seed=2, faults=["spall", "crack"], state=1, params=params)
    _same_objects(a, b)
    assert (a.patches, a.defects, a.faults, a.metadata) == (
        b.patches,
        b.defects,
        b.faults,
        b.metadata,
    )
    c = soffit.build(seed=2, faults=["spall", "crack"], state=4, params=params)
    _same_objects(a, c)
    assert _geometry(a) == _geometry(c) and a.patches == c.patches
    assert c.ambient_temperature_c != a.ambient_temperature_c
    assert abs(c.ambient_temperature_c - a.ambient_temperature_c) <= 2.0


def test_baseline_defects(garage: Scene) -> None:
    p = soffit.SoffitParams()
    kinds = [d.kind for d in garage.defects]
    assert kinds.count("spall") == p.n_spalls
    assert kinds.count("crack") == p.n_cracks
    assert kinds.count("delamination") == p.n_delaminations
    assert garage.faults == () and all(d.extra["baseline"] for d in garage.defects)
    assert [d.defect_id for d in garage.defects] == list(range(1, len(garage.defects) + 1))


@pytest.mark.parametrize("kind", ALL_FAULTS)
def test_each_fault_adds_exactly_its_defect(garage: Scene, kind: str) -> None:
    scene = soffit.build(seed=5, faults=[kind], state=2)
    before = _geometry(garage)
    after = _geometry(scene)
    # the new defect is placed after the baseline ones of its kind; nothing else moves
    (new,) = [d for d in scene.defects if not d.extra["baseline"]]
    assert sorted(set(after) - set(before), key=str) == [
        (
            new.defect_id,
            new.kind,
            new.object_id,
            new.outline,
            new.area_m2,
            new.length_m,
            new.width_m,
            new.depth_m,
        )
    ]
    assert len(scene.defects) == len(garage.defects) + 1
    (truth,) = scene.faults
    assert truth.kind == new.kind == kind and truth.object_id == new.object_id
    assert truth.params["defect_id"] == new.defect_id and new.extra["fault_id"] == truth.fault_id
    p = soffit.SoffitParams()
    if kind == "crack":
        pts = np.asarray(new.outline)
        assert new.length_m == pytest.approx(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        assert new.area_m2 is None
        assert p.crack_width_range_m[0] <= new.width_m <= p.crack_width_range_m[1]
        assert 0.5 * p.crack_length_range_m[0] <= new.length_m <= p.crack_length_range_m[1] + 1e-9
        (line,) = [pa for pa in scene.patches if pa.label == "crack" and pa.polygon == new.outline]
        assert line.shape == "polyline" and line.width_m == new.width_m
        (halo,) = [
            pa for pa in scene.patches if pa.label == "crack_halo" and pa.polygon == new.outline
        ]
        assert halo.width_m >= 3 * new.width_m and halo.rgb_alpha < 1
    else:
        lo, hi = p.spall_area_range_m2 if kind == "spall" else p.delamination_area_range_m2
        assert 0.2 * lo <= new.area_m2 <= hi * 1.0001
        # the outline is counter-clockwise seen from below: clockwise in xy
        assert new.area_m2 == pytest.approx(-_shoelace_xy(new.outline), rel=1e-9)
        assert new.extra["hull_area_m2"] >= new.area_m2 - 1e-9


def _deck(scene: Scene) -> SceneObject:
    return scene.object(scene.metadata["deck_instance_id"])


@pytest.mark.parametrize("which", ["faulted", "bridge"])
def test_spalls_are_real_depressions(which: str, request: pytest.FixtureRequest) -> None:
    scene: Scene = request.getfixturevalue(which)
    deck = _deck(scene)
    H = scene.metadata["soffit_z_m"]
    v, f = deck.vertices, deck.triangles
    spalls = [d for d in scene.defects if d.kind == "spall"]
    assert spalls
    for d in spalls:
        poly = np.asarray(d.outline)[:, :2]
        inside = _inside(poly, v[:, :2]) & (np.abs(v[:, 2] - H) < 0.5)
        depth = v[inside, 2] - H
        assert depth.max() == pytest.approx(d.depth_m, abs=1e-12)  # deepest vertex: depth_m
        assert depth.min() >= -1e-12
        # seen from below: a vertical ray at the centre reaches depth_m into the slab
        cx, cy, _ = d.extra["center_m"]
        ans = _cast(scene, np.array([[cx, cy, 0.5, 0, 0, 1.0]]))
        assert 0.5 + ans["t_hit"][0] == pytest.approx(H + d.depth_m, abs=1e-5)
        assert ans["geometry_ids"][0] == [o.instance_id for o in scene.objects].index(
            deck.instance_id
        )
        # the mesh's displaced volume is the recorded volume (a linear interpolation of depth)
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        ab, ac = (b - a)[:, :2], (c - a)[:, :2]
        proj = 0.5 * np.abs(ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
        mid = (a + b + c)[:, :2] / 3
        sel = _inside(poly, mid)
        volume = float(np.sum(proj[sel] * ((a + b + c)[sel, 2] / 3 - H)))
        assert volume == pytest.approx(d.extra["volume_m3"], rel=1e-6)
        assert soffit.spall_volume_m3(
            d.area_m2, d.depth_m, d.extra["edge_fraction"]
        ) == pytest.approx(volume, rel=1e-6)
    # outside every defect's host the soffit is flat
    flat = np.ones(len(v), dtype=bool)
    for d in scene.defects:
        if d.kind != "crack":
            flat &= ~_inside(np.asarray(d.outline)[:, :2], v[:, :2])
    near = flat & (np.abs(v[:, 2] - H) < 0.07)
    assert np.allclose(v[near, 2], H, atol=1e-12)


def test_delaminations_are_raised_warm_and_discoloured(faulted: Scene) -> None:
    p = soffit.SoffitParams()
    deck = _deck(faulted)
    H = faulted.metadata["soffit_z_m"]
    delams = [d for d in faulted.defects if d.kind == "delamination"]
    assert delams
    for d in delams:
        inside = _inside(np.asarray(d.outline)[:, :2], deck.vertices[:, :2])
        inside &= np.abs(deck.vertices[:, 2] - H) < 0.05
        raised = H - deck.vertices[inside, 2]
        assert raised.max() == pytest.approx(p.delamination_raise_m) and raised.min() >= -1e-12
        (patch,) = [
            pa for pa in faulted.patches if pa.label == "delamination" and pa.polygon == d.outline
        ]
        lo, hi = p.delamination_delta_t_range_c
        assert lo <= patch.delta_t_c == d.extra["delta_t_c"] <= hi
        assert patch.rgb is not None and 0 < patch.rgb_alpha < 0.5 and patch.edge_m > 0


def test_defects_and_rebar_lie_on_their_surfaces(faulted: Scene, bridge: Scene) -> None:
    for scene in (faulted, bridge):
        seen_vertical = False
        for d in scene.defects:
            obj = scene.object(d.object_id)
            assert _distance_to(obj, np.asarray(d.outline)).max() < 1e-3, (
                d.kind,
                d.extra["surface"],
            )
            seen_vertical |= d.kind == "crack" and d.extra["surface"] != "soffit"
            if d.kind == "crack":
                assert obj.label in ("deck", "column", "abutment")
            else:
                assert obj.label == "deck"
        rebar = [pa for pa in scene.patches if pa.label == "exposed_rebar"]
        for pa in rebar:
            assert _distance_to(scene.object(pa.object_id), np.asarray(pa.polygon)).max() < 1e-3
    assert any(pa.label == "exposed_rebar" for pa in faulted.patches + bridge.patches)
    spall_patches = [pa for pa in faulted.patches if pa.label == "spall"]
    assert spall_patches and all(pa.rgb is not None for pa in spall_patches)


def test_vertical_cracks_exist() -> None:
    hosts = set()
    for seed in range(4):
        for scene in (soffit.build(seed=seed), soffit.build(seed=seed, params=BRIDGE)):
            hosts |= {scene.object(d.object_id).label for d in scene.defects if d.kind == "crack"}
    assert {"deck", "column", "abutment"} <= hosts


@pytest.mark.parametrize("which", ["faulted", "bridge"])
def test_meshes_are_clean_and_face_the_route(which: str, request: pytest.FixtureRequest) -> None:
    scene: Scene = request.getfixturevalue(which)
    total = 0
    for o in scene.objects:
        v, f = o.vertices, o.triangles
        assert f.min() >= 0 and f.max() < len(v) and f.dtype == np.int32
        area = 0.5 * np.linalg.norm(
            np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1
        )
        assert area.min() > 1e-9, o.name
        total += len(f)
        if o.label in ("column", "beam", "abutment", "deck"):  # closed: positive signed volume
            a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
            assert np.einsum("ij,ij->i", a, np.cross(b, c)).sum() > 0, o.name
    assert total <= 200_000
    labels = {o.label for o in scene.objects}
    assert {"floor", "deck", "column", "beam"} <= labels
    wp = soffit.route_waypoints(scene)
    eyes = wp[:: max(1, len(wp) // 6)] + np.array([0, 0, 0.6])
    rng = np.random.default_rng(0)
    d = rng.normal(size=(len(eyes), 3000, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    rays = np.concatenate([np.repeat(eyes[:, None], 3000, axis=1), d], axis=2).reshape(-1, 6)
    ans = _cast(scene, rays)
    hit = np.isfinite(ans["t_hit"])
    cos = np.einsum("ij,ij->i", ans["primitive_normals"], rays[:, 3:])[hit]
    assert hit.sum() > 5000 and (cos < 0).mean() > 0.999


def test_route(garage: Scene, bridge: Scene) -> None:
    for scene in (garage, bridge):
        wp = soffit.route_waypoints(scene)
        assert wp.ndim == 2 and wp.shape[1] == 3 and np.all(wp[:, 2] == 0.0)
        lo, hi = np.asarray(scene.bounds_m[0]), np.asarray(scene.bounds_m[1])
        assert np.all(wp[:, :2] >= lo[:2]) and np.all(wp[:, :2] <= hi[:2])
        # clear of the columns by more than a UGV's half width
        cols = np.asarray(scene.metadata["columns_m"])
        gap = np.linalg.norm(wp[:, None, :2] - cols[None], axis=2).min()
        assert gap > 1.0
        assert np.linalg.norm(np.diff(wp, axis=0), axis=1).max() <= 0.5 + 1e-9


def test_bad_input() -> None:
    with pytest.raises(InputError, match="fault kind"):
        soffit.build(faults=["water_infiltration"])
    with pytest.raises(InputError, match="structure"):
        soffit.build(params={"structure": "tunnel"})
    with pytest.raises(InputError, match="unknown parameter"):
        soffit.build(params={"n_spall": 1})
    many = soffit.build(seed=0, faults=ALL_FAULTS * 3)
    assert len(many.faults) == 9
