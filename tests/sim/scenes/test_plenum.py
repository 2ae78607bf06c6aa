"""The plenum scene (STF-Inspector): determinism, a site per seed, faults changing exactly their
object by the recorded amount, wet patches cooling toward the wet-bulb, sound meshes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.sim.platforms import PLATFORM_NAMES
from anomap.sim.scene import Scene, SceneObject
from anomap.sim.scenes import plenum

SENSOR_KEYS = {
    "lidar_vlp16", "lidar_os1_32", "rgb", "depth_l515", "thermal_lepton", "thermal_a70",
    "thermal_640x512", "acoustic", "imu", "env",
}  # fmt: skip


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


def _assert_same_scene(a: Scene, b: Scene) -> None:
    assert len(a.objects) == len(b.objects)
    for oa, ob in zip(a.objects, b.objects, strict=True):
        assert oa.instance_id == ob.instance_id
        assert _geometry_equal(oa, ob)
        assert oa.temperature_c == ob.temperature_c
    assert a.patches == b.patches
    assert a.sources == b.sources
    assert a.faults == b.faults
    assert a.defects == b.defects
    assert (a.ambient_temperature_c, a.ambient_humidity) == (
        b.ambient_temperature_c,
        b.ambient_humidity,
    )
    assert json.dumps(a.metadata, sort_keys=True) == json.dumps(b.metadata, sort_keys=True)


def _check_mesh(obj: SceneObject) -> None:
    """Valid indices, no degenerate triangle, every closed part oriented outward (Open3D)."""
    import open3d as o3d

    v, tri = obj.vertices, obj.triangles
    assert v.dtype == np.float64 and v.ndim == 2 and v.shape[1] == 3
    assert tri.dtype == np.int32 and tri.ndim == 2 and tri.shape[1] == 3 and len(tri) > 0
    assert tri.min() >= 0 and tri.max() < len(v)
    p = v[tri]
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    longest = np.max(np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2), axis=1)
    assert (2 * area / longest).min() > 1e-5, f"{obj.name}: a degenerate triangle"
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(tri))
    clusters = np.asarray(mesh.cluster_connected_triangles()[0])
    for c in np.unique(clusters):
        t = tri[clusters == c]
        edges = np.sort(t[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        if not np.all(counts == 2):
            continue  # an open part (quad, pit lining): its normals are checked by the scene's tests
        q = v[t]
        volume = np.einsum("ij,ij->i", q[:, 0], np.cross(q[:, 1], q[:, 2])).sum() / 6.0
        assert volume > 0, f"{obj.name}: a closed part with inward normals"
    if mesh.is_watertight():
        assert mesh.get_volume() == pytest.approx(
            np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0, rel=1e-9
        )


def _changed_ids(a: Scene, b: Scene) -> set[int]:
    ids_a = {o.instance_id: o for o in a.objects}
    ids_b = {o.instance_id: o for o in b.objects}
    changed = set(ids_a) ^ set(ids_b)
    for i in set(ids_a) & set(ids_b):
        if not _geometry_equal(ids_a[i], ids_b[i]):
            changed.add(i)
    return changed


# --------------------------------------------------------------------------------------------
# fixtures


@pytest.fixture(scope="module")
def base() -> Scene:
    return plenum.build(seed=3, state=2)


@pytest.fixture(scope="module")
def full() -> Scene:
    return plenum.build(seed=3, state=2, faults=plenum.FAULT_KINDS)


# --------------------------------------------------------------------------------------------
# tests


def test_interface() -> None:
    assert plenum.NAME == "plenum"
    assert plenum.DEFAULT_PLATFORM in PLATFORM_NAMES
    assert set(plenum.DEFAULT_SENSORS) <= SENSOR_KEYS
    assert len(set(plenum.FAULT_KINDS)) == len(plenum.FAULT_KINDS) == 5


def test_deterministic(full: Scene) -> None:
    again = plenum.build(seed=3, state=2, faults=plenum.FAULT_KINDS)
    _assert_same_scene(full, again)


def test_params_round_trip_through_json(full: Scene) -> None:
    params = json.loads(json.dumps(full.metadata["params"]))
    _assert_same_scene(
        full, plenum.build(seed=3, state=2, faults=plenum.FAULT_KINDS, params=params)
    )
    with pytest.raises(InputError, match="unknown parameter"):
        plenum.build(params={"tile_size": 0.6})


def test_layout_depends_on_seed_only(base: Scene) -> None:
    s0 = plenum.build(seed=3, state=0)
    assert _changed_ids(s0, base) == set()
    # the nuisance: ambient ±1 °C, RH ±5 %, a slight drift
    p = plenum.PlenumParams()
    for s in (s0, base):
        assert abs(s.ambient_temperature_c - p.ambient_temperature_c) <= p.ambient_jitter_c
        assert abs(s.ambient_humidity - p.ambient_humidity) <= p.humidity_jitter + 1e-12
    dt = [
        abs(a.temperature_c - b.temperature_c)
        for a, b in zip(s0.objects, base.objects, strict=True)
    ]
    assert 0 < max(dt) < 2.5
    other = plenum.build(seed=4, state=0)
    assert _changed_ids(s0, other)  # another seed, another site


def test_faults_change_exactly_their_objects(base: Scene, full: Scene) -> None:
    changed = _changed_ids(base, full)
    assert changed == set(full.metadata["changed_object_ids"]) - {
        t.object_id for t in full.faults if t.params["class"] == "water_leak"
    }
    assert [t.kind for t in full.faults] == list(plenum.FAULT_KINDS)
    assert full.metadata["labels"] == {"structure_deformation": 1, "water_leakage": 1}
    assert base.metadata["labels"] == {"structure_deformation": 0, "water_leakage": 0}
    assert base.faults == () and base.patches == ()
    json.dumps(full.metadata)


@pytest.mark.parametrize(
    ("kind", "lo", "hi"),
    [("displacement_small", 0.010, 0.020), ("displacement_large", 0.040, 0.050)],
)
def test_displacement_moves_one_member_by_the_recorded_vector(
    base: Scene, kind: str, lo: float, hi: float
) -> None:
    for seed_state in range(4):
        faulted = plenum.build(seed=3, state=2, faults=(kind,) * (1 + seed_state % 2))
        for truth in faulted.faults:
            d = np.asarray(truth.params["displacement_m"])
            assert lo <= np.linalg.norm(d) <= hi
            assert truth.params["magnitude_m"] == pytest.approx(np.linalg.norm(d))
            before, after = base.object(truth.object_id), faulted.object(truth.object_id)
            assert after.label in ("beam", "pipe", "duct")
            shift = after.vertices - before.vertices
            np.testing.assert_allclose(shift.mean(axis=0), d, atol=1e-12)
            np.testing.assert_allclose(shift, np.broadcast_to(d, shift.shape), atol=1e-12)
        assert _changed_ids(base, faulted) == {t.object_id for t in faulted.faults}


def test_foreign_object_rests_on_a_tile_or_beam(base: Scene) -> None:
    hosts = set()
    for state in range(1, 13):
        s0 = plenum.build(seed=3, state=state)
        s = plenum.build(seed=3, state=state, faults=("foreign_object",))
        (truth,) = s.faults
        new = s.object(truth.object_id)
        assert truth.object_id == max(o.instance_id for o in s0.objects) + 1
        assert new.label == "foreign_object"
        assert _changed_ids(s0, s) == {truth.object_id}
        host = s.object(truth.params["resting_on_id"])
        hosts.add(host.label)
        if host.label == "ceiling_tile":
            assert new.vertices[:, 2].min() == pytest.approx(host.vertices[:, 2].max())
        else:  # a bag hung under the beam's bottom flange
            assert truth.params["hung_below"] and truth.params["object_kind"] == "bag"
            assert new.vertices[:, 2].max() == pytest.approx(host.vertices[:, 2].min())
        lo, hi = new.bounds
        np.testing.assert_allclose(truth.position, (lo + hi) / 2)
        q = new.vertices[new.triangles]
        volume = np.einsum("ij,ij->i", q[:, 0], np.cross(q[:, 1], q[:, 2])).sum() / 6.0
        assert volume == pytest.approx(np.prod(truth.params["size_m"]))
    assert hosts == {"ceiling_tile", "beam"}


def test_water_leaks_cool_toward_wet_bulb_and_darken(base: Scene) -> None:
    partial, saturated = [], []
    for state in range(1, 7):
        s = plenum.build(seed=3, state=state, faults=("water_leak_partial", "water_leak_saturated"))
        s0 = plenum.build(seed=3, state=state)
        assert _changed_ids(s0, s) == set()  # a wet surface: same geometry
        assert s.ambient_humidity == pytest.approx(s0.ambient_humidity + 0.07)
        for truth, patch in zip(s.faults, s.patches, strict=True):
            host = s.object(truth.object_id)
            assert patch.object_id == host.instance_id and host.label in ("ceiling_tile", "beam")
            assert patch.delta_t_c == truth.params["delta_t_c"] < 0
            assert host.temperature_c + patch.delta_t_c >= truth.params["wet_bulb_c"]
            assert patch.rgb is not None and sum(patch.rgb) < sum(host.material.albedo_rgb)
            assert patch.radius_m == truth.params["radius_m"]
            # the patch centre lies on the host's surface
            d = np.abs(host.vertices[:, 2] - patch.center[2]).min()
            assert d < 1e-9
            (partial if truth.kind == "water_leak_partial" else saturated).append(
                (patch.radius_m, -patch.delta_t_c)
            )
    assert all(0.05 <= r <= 0.10 for r, _ in partial)
    assert all(0.15 <= r <= 0.25 for r, _ in saturated)
    assert max(dt for _, dt in partial) < min(dt for _, dt in saturated)


def test_unknown_or_too_many_faults() -> None:
    with pytest.raises(InputError, match="cannot inject"):
        plenum.build(faults=("crack",))
    with pytest.raises(InputError, match="sequence"):
        plenum.build(faults="foreign_object")
    with pytest.raises(InputError, match="no object left"):
        plenum.build(faults=("displacement_small",) * 40)


def test_meshes_are_sound_and_small(full: Scene) -> None:
    for obj in full.objects:
        _check_mesh(obj)
    assert sum(len(o.triangles) for o in full.objects) < 200_000
    labels = {o.label for o in full.objects}
    assert {"beam", "pipe", "duct", "hanger", "cable_tray", "ceiling_tile", "slab"} <= labels
    assert len({o.instance_id for o in full.objects}) == len(full.objects)


def test_capture_poses_look_around_inside_the_opening(base: Scene) -> None:
    import open3d as o3d

    poses = plenum.capture_poses(base)
    waypoints = plenum.route_waypoints(base)
    assert poses.shape == (8, 4, 4) and waypoints.shape == (1, 3)
    np.testing.assert_allclose(poses[:, :3, 3], np.repeat(waypoints, 8, axis=0))
    for T in poses:
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    opening = base.metadata["access_opening"]
    hub = waypoints[0]
    assert np.abs(hub[:2] - opening["center_m"][:2]).max() < 1e-12
    assert opening["center_m"][2] + 0.3 < hub[2] <= 3.75
    # the hub sees something in every direction, and nothing is within 0.3 m of it
    rc = o3d.t.geometry.RaycastingScene()
    for o in base.objects:
        rc.add_triangles(o.vertices.astype(np.float32), o.triangles.astype(np.uint32))
    dirs = poses[:, :3, 0]
    rays = np.concatenate([np.repeat(hub[None], len(dirs), 0), dirs], axis=1).astype(np.float32)
    t_hit = rc.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    assert np.all(np.isfinite(t_hit)) and t_hit.min() > 0.3


def test_faults_on_surfaces_are_in_the_hubs_view() -> None:
    """Foreign objects and wet patches are unoccluded from the hub and within the L515 colour
    camera's vertical field of view (43°) of a level hub."""
    import open3d as o3d

    seen = 0
    for state in range(1, 7):
        s = plenum.build(
            seed=5,
            state=state,
            faults=("foreign_object", "water_leak_saturated", "water_leak_partial"),
        )
        hub = plenum.route_waypoints(s)[0]
        rc = o3d.t.geometry.RaycastingScene()
        gids = [
            rc.add_triangles(o.vertices.astype(np.float32), o.triangles.astype(np.uint32))
            for o in s.objects
        ]
        for truth in s.faults:
            target = np.asarray(truth.position)
            d = target - hub
            dist = float(np.linalg.norm(d))
            assert abs(np.degrees(np.arcsin(d[2] / dist))) < 21.5
            ray = np.array([[*hub, *(d / dist)]], dtype=np.float32)
            hit = rc.cast_rays(o3d.core.Tensor(ray))
            obj = s.objects[gids.index(int(hit["geometry_ids"].numpy()[0]))]
            assert obj.instance_id == truth.object_id
            assert float(hit["t_hit"].numpy()[0]) <= dist + 1e-4
            seen += 1
    assert seen == 18


def test_displacement_never_picks_a_part_hidden_from_the_opening() -> None:
    # a hidden pick is drawn again among the visible parts; a visible pick is kept as is
    def part(i: int, name: str) -> plenum._Part:
        return plenum._Part(
            i, name, "pipe", "pipe", (np.zeros((0, 3)), np.zeros((0, 3), int)), None, 0.0
        )  # type: ignore[arg-type]

    options = [part(1, "hot_water_supply"), part(2, "sprinkler_main"), part(3, "chilled_water")]
    for seed in range(40):
        got = plenum._pick(np.random.default_rng(seed), options, "displacement_large")
        assert got.name not in plenum.HIDDEN_FROM_OPENING
        first = options[int(np.random.default_rng(seed).integers(len(options)))]
        if first.name not in plenum.HIDDEN_FROM_OPENING:
            assert got is first
