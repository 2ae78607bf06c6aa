"""The furnace scene (Basmaji et al.): pit widths in the paper's classes, measured on the meshes;
narrow/wide faults deforming exactly one pit; peepholes; a gap-free floor; the zig-zag route."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.sim.platforms import PLATFORM_NAMES
from anomap.sim.scene import Scene, SceneObject
from anomap.sim.scenes import furnace

SENSOR_KEYS = {
    "lidar_vlp16", "lidar_os1_32", "rgb", "depth_l515", "thermal_lepton", "thermal_a70",
    "thermal_640x512", "acoustic", "imu", "env",
}  # fmt: skip
LEVELS = {"top": 0.0, "third_1": 1 / 3, "third_2": 2 / 3, "bottom": 1.0}


# --------------------------------------------------------------------------------------------
# helpers (the same checks in each scene's tests)


def _geometry_equal(a: SceneObject, b: SceneObject) -> bool:
    return (
        a.name == b.name
        and a.label == b.label
        and a.material == b.material
        and np.array_equal(a.vertices, b.vertices)
        and np.array_equal(a.triangles, b.triangles)
    )


def _changed_ids(a: Scene, b: Scene) -> set[int]:
    ids_a = {o.instance_id: o for o in a.objects}
    ids_b = {o.instance_id: o for o in b.objects}
    changed = set(ids_a) ^ set(ids_b)
    for i in set(ids_a) & set(ids_b):
        if not _geometry_equal(ids_a[i], ids_b[i]):
            changed.add(i)
    return changed


def _check_mesh(obj: SceneObject) -> bool:
    """Valid indices, no degenerate triangle, every closed part oriented outward (Open3D).
    True when the whole object is closed."""
    import open3d as o3d

    v, tri = obj.vertices, obj.triangles
    assert v.dtype == np.float64 and tri.dtype == np.int32 and len(tri) > 0
    assert tri.min() >= 0 and tri.max() < len(v)
    p = v[tri]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    longest = np.max(np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2), axis=1)
    assert (2 * area / longest).min() > 1e-5, f"{obj.name}: a degenerate triangle"
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(tri))
    clusters = np.asarray(mesh.cluster_connected_triangles()[0])
    closed_all = True
    for c in np.unique(clusters):
        t = tri[clusters == c]
        edges = np.sort(t[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        if not np.all(counts == 2):
            closed_all = False
            continue
        q = v[t]
        volume = np.einsum("ij,ij->i", q[:, 0], np.cross(q[:, 1], q[:, 2])).sum() / 6.0
        assert volume > 0, f"{obj.name}: a closed part with inward normals"
    if mesh.is_watertight():
        assert mesh.get_volume() > 0
    return closed_all


def _mesh_widths(scene: Scene, pit_meta: dict) -> dict[str, float]:
    """The pit's width at mid-length at each level, measured on its mesh vertices."""
    obj = scene.object(pit_meta["object_id"])
    xc, yc, _ = pit_meta["center_m"]
    p = furnace.FurnaceParams()
    cell_hx = (p.flue_wall_pitch_m - p.flue_top_width_m) / 2
    v = obj.vertices
    out = {}
    for name, s in LEVELS.items():
        sel = (
            (np.abs(v[:, 2] + p.pit_depth_m * s) < 1e-9)
            & (np.abs(v[:, 1] - yc) < 1e-9)
            & (np.abs(v[:, 0] - xc) < cell_hx - 1e-6)
            & (np.abs(v[:, 0] - xc) > 1e-6)  # not the floor's fan centre
        )
        assert sel.sum() == 2, (name, sel.sum())
        out[name] = float(np.ptp(v[sel, 0]))
    return out


@pytest.fixture(scope="module")
def base() -> Scene:
    return furnace.build(seed=11, state=1)


# --------------------------------------------------------------------------------------------


def test_interface() -> None:
    assert furnace.NAME == "furnace"
    assert furnace.DEFAULT_PLATFORM == "drone_lawnmower" in PLATFORM_NAMES
    assert set(furnace.DEFAULT_SENSORS) <= SENSOR_KEYS and "rgb" in furnace.DEFAULT_SENSORS
    assert furnace.FAULT_KINDS == ("narrow_pit", "wide_pit")
    assert [furnace.width_class(w) for w in (0.70, 0.745, 0.80, 0.87, 0.95)] == [
        "narrow", "unclassified", "normal", "unclassified", "wide",
    ]  # fmt: skip


def test_deterministic_and_layout_depends_on_seed_only(base: Scene) -> None:
    again = furnace.build(seed=11, state=1)
    for a, b in zip(base.objects, again.objects, strict=True):
        assert _geometry_equal(a, b) and a.temperature_c == b.temperature_c
    assert (base.patches, base.defects) == (again.patches, again.defects)
    assert json.dumps(base.metadata) == json.dumps(again.metadata)
    s0 = furnace.build(seed=11, state=0)
    assert _changed_ids(s0, base) == set()
    assert [d.width_m for d in s0.defects] == [d.width_m for d in base.defects]
    assert (
        0
        < max(
            abs(a.temperature_c - b.temperature_c)
            for a, b in zip(s0.objects, base.objects, strict=True)
        )
        < 6
    )
    assert _changed_ids(s0, furnace.build(seed=12))
    params = json.loads(json.dumps(base.metadata["params"]))
    assert furnace.build(seed=11, state=1, params=params).defects == base.defects


def test_healthy_pits_are_normal_and_measure_as_recorded(base: Scene) -> None:
    assert len(base.defects) == 48 and base.faults == ()
    for d, meta in zip(base.defects, base.metadata["pits"], strict=True):
        assert d.kind == "pit" and d.extra["class"] == meta["class"] == "normal"
        assert 0.760 <= d.width_m <= 0.840
        assert d.depth_m == 4.6
        assert all(w == d.width_m for w in d.extra["widths_m"].values())
        measured = _mesh_widths(base, meta)
        for k in LEVELS:
            assert measured[k] == pytest.approx(d.extra["widths_m"][k], abs=1e-9)
        assert d.area_m2 == pytest.approx(d.width_m * d.length_m, rel=1e-9)


@pytest.mark.parametrize(
    ("kind", "cls", "lo", "hi"),
    [("narrow_pit", "narrow", 0.66, 0.72), ("wide_pit", "wide", 0.91, 0.96)],
)
def test_deformed_pits_fall_in_their_class(
    base: Scene, kind: str, cls: str, lo: float, hi: float
) -> None:
    s = furnace.build(seed=11, state=1, faults=(kind, kind, kind))
    assert len({t.object_id for t in s.faults}) == 3
    assert _changed_ids(base, s) == {t.object_id for t in s.faults}
    by_obj = {d.object_id: d for d in s.defects}
    for truth in s.faults:
        d = by_obj[truth.object_id]
        assert truth.kind == kind and truth.params["width_class"] == cls == d.extra["class"]
        assert lo <= d.width_m <= hi and d.width_m == pytest.approx(truth.params["width_m"])
        assert truth.params["nominal_width_m"] == base.defects[d.defect_id - 1].width_m
        meta = s.metadata["pits"][d.defect_id - 1]
        measured = _mesh_widths(s, meta)
        for k in LEVELS:
            assert measured[k] == pytest.approx(d.extra["widths_m"][k], abs=1e-9)
        assert measured["bottom"] == pytest.approx(truth.params["nominal_width_m"], abs=1e-9)
        np.testing.assert_allclose(truth.position, meta["center_m"])
    faulted = {t.object_id for t in s.faults}
    others = [d for d in s.defects if d.object_id not in faulted]
    assert len(others) == 45 and all(d.extra["class"] == "normal" for d in others)


def test_meshes_normals_and_peepholes(base: Scene) -> None:
    p = furnace.FurnaceParams()
    s = furnace.build(seed=11, state=1, faults=("narrow_pit", "wide_pit"))
    for obj in s.objects:
        closed = _check_mesh(obj)
        assert closed == (obj.label != "pit"), obj.name
        if obj.label == "pit":
            tri = obj.vertices[obj.triangles]
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            flat = np.abs(n[:, 2]) > 0.999
            assert np.all(n[flat, 2] > 0)  # rim and floor face up
            meta = next(m for m in s.metadata["pits"] if m["object_id"] == obj.instance_id)
            to_axis = np.asarray(meta["center_m"])[:2] - tri[~flat].mean(axis=1)[:, :2]
            assert np.all(np.einsum("ij,ij->i", n[~flat, :2], to_axis) > 0)  # walls face the cavity
    assert sum(len(o.triangles) for o in s.objects) < 200_000
    peep = [q for q in s.patches if q.label == "peephole"]
    assert len(peep) == (p.pits_per_section + 1) * p.sections * 3
    for q in peep:
        wall = s.object(q.object_id)
        assert wall.label == "flue_wall" and q.center[2] == 0.0
        lo, hi = wall.bounds
        assert lo[0] + q.radius_m <= q.center[0] <= hi[0] - q.radius_m
        assert q.rgb is not None and np.ptp(q.rgb) < 0.05  # grey: low saturation


def test_floor_plane_is_tiled_without_gaps_or_overlaps(base: Scene) -> None:
    top_area = 0.0
    for obj in base.objects:
        tri = obj.vertices[obj.triangles]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        up = (np.abs(tri[:, :, 2]).max(axis=1) < 1e-12) & (n[:, 2] > 0)
        top_area += 0.5 * n[up, 2].sum()
    top_area += sum(d.area_m2 for d in base.defects)
    (x0, y0, _), (x1, y1, _) = base.bounds_m
    assert top_area == pytest.approx((x1 - x0) * (y1 - y0), rel=1e-9)


def test_route_is_a_z_pattern_over_the_pits(base: Scene) -> None:
    route = furnace.route_waypoints(base)
    assert route.ndim == 2 and route.shape[1] == 3 and np.all(route[:, 2] == 0.0)
    assert route[1, 1] > route[0, 1] and route[3, 1] < route[2, 1]  # north, then south
    assert np.all(np.diff(route[::2, 0]) > 0)  # stepping east
    pits = np.array([m["center_m"] for m in base.metadata["pits"]])
    lo, hi = route.min(axis=0), route.max(axis=0)
    assert np.all(pits[:, :2] > lo[:2]) and np.all(pits[:, :2] < hi[:2])
    poses = furnace.capture_poses(base)
    assert poses.shape == (48, 4, 4)
    np.testing.assert_allclose(poses[:, 2, 3], 1.5)
    with pytest.raises(InputError, match="cannot inject"):
        furnace.build(faults=("crack",))
    with pytest.raises(InputError, match="no pit left"):
        furnace.build(faults=("wide_pit",) * 49)
