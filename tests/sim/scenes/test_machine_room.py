"""The machine-room scene (TA-Mapping): the designed alarm configuration (hot + loud board, hot
silent radiator, loud cool manipulator, 40 °C display, a floor under the leak), faults,
determinism and sound meshes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.sim.platforms import PLATFORM_NAMES
from anomap.sim.scene import Scene, SceneObject
from anomap.sim.scenes import machine_room

SENSOR_KEYS = {
    "lidar_vlp16", "lidar_os1_32", "rgb", "depth_l515", "thermal_lepton", "thermal_a70",
    "thermal_640x512", "acoustic", "imu", "env",
}  # fmt: skip
ALARM_C, ALARM_DB, MAP_C = 50.0, 50.0, 35.0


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


def _changed_ids(a: Scene, b: Scene) -> set[int]:
    ids_a = {o.instance_id: o for o in a.objects}
    ids_b = {o.instance_id: o for o in b.objects}
    changed = set(ids_a) ^ set(ids_b)
    for i in set(ids_a) & set(ids_b):
        if not _geometry_equal(ids_a[i], ids_b[i]):
            changed.add(i)
    return changed


def _max_temperature(scene: Scene, obj: SceneObject) -> float:
    return obj.temperature_c + max(
        [0.0, *(p.delta_t_c for p in scene.patches if p.object_id == obj.instance_id)]
    )


# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module", params=[0, 7])
def scene(request: pytest.FixtureRequest) -> Scene:
    return machine_room.build(seed=request.param, state=request.param % 3)


def test_interface() -> None:
    assert machine_room.NAME == "machine_room"
    assert machine_room.DEFAULT_PLATFORM == "ground_route" in PLATFORM_NAMES
    assert set(machine_room.DEFAULT_SENSORS) <= SENSOR_KEYS
    assert {"thermal_a70", "acoustic"} <= set(machine_room.DEFAULT_SENSORS)
    assert machine_room.FAULT_KINDS == ("hot_spot", "air_leak")


def test_deterministic_and_layout_depends_on_seed_only() -> None:
    a = machine_room.build(seed=5, state=1, faults=("hot_spot", "air_leak"))
    b = machine_room.build(seed=5, state=1, faults=("hot_spot", "air_leak"))
    for oa, ob in zip(a.objects, b.objects, strict=True):
        assert _geometry_equal(oa, ob) and oa.temperature_c == ob.temperature_c
    assert (a.patches, a.sources, a.faults) == (b.patches, b.sources, b.faults)
    assert json.dumps(a.metadata) == json.dumps(b.metadata)
    s0, s2 = machine_room.build(seed=5, state=0), machine_room.build(seed=5, state=2)
    assert _changed_ids(s0, s2) == set()
    assert abs(s0.ambient_temperature_c - s2.ambient_temperature_c) <= 2.0
    assert _changed_ids(s0, a) == set()  # faults are patches and sources, not geometry
    assert _changed_ids(s0, machine_room.build(seed=6))
    params = json.loads(json.dumps(a.metadata["params"]))
    c = machine_room.build(seed=5, state=1, faults=("hot_spot", "air_leak"), params=params)
    assert (c.patches, c.sources, c.faults) == (a.patches, a.sources, a.faults)


def test_designed_alarm_configuration(scene: Scene) -> None:
    objs = {o.name: o for o in scene.objects}
    sources_on = {
        o.instance_id: [s for s in scene.sources if s.object_id == o.instance_id]
        for o in scene.objects
    }
    # the test board: hot above the alarm AND leaking above the alarm, close together
    board = objs["test_board"]
    hot = [
        p
        for p in scene.patches
        if p.object_id == board.instance_id and board.temperature_c + p.delta_t_c > ALARM_C
    ]
    loud = [s for s in sources_on[board.instance_id] if s.spl_db_at_1m > ALARM_DB]
    assert len(hot) == 1 and len(loud) == 1
    assert np.linalg.norm(np.subtract(hot[0].center, loud[0].position)) < 0.3
    # the hot silent radiator
    radiator = objs["radiator"]
    assert radiator.temperature_c > ALARM_C and not sources_on[radiator.instance_id]
    # the loud cool manipulator
    manip = objs["manipulator_1"]
    assert max(s.spl_db_at_1m for s in sources_on[manip.instance_id]) > ALARM_DB
    assert _max_temperature(scene, manip) < MAP_C
    # the warm display: a warning, not an alarm
    display = objs["display"]
    assert MAP_C < display.temperature_c < ALARM_C and not sources_on[display.instance_id]
    assert display.temperature_c == pytest.approx(40.0, abs=1.0)
    # nothing else alarms or even warms above the map threshold
    special = {board.instance_id, radiator.instance_id, manip.instance_id, display.instance_id}
    for o in scene.objects:
        if o.instance_id not in special:
            assert _max_temperature(scene, o) < MAP_C, o.name
            assert all(s.spl_db_at_1m < ALARM_DB for s in sources_on[o.instance_id]), o.name
    findings = scene.metadata["expected_findings"]
    alarms = {f["id"]: f for f in findings if f["kind"] == "alarm"}
    assert scene.metadata["expected_alarm_count"] == 3
    assert sorted(alarms) == ["loud_manipulator", "radiator", "test_board"]
    assert alarms["test_board"]["modalities"] == ["thermal", "acoustic"]
    assert alarms["radiator"]["modalities"] == ["thermal"]
    assert alarms["loud_manipulator"]["modalities"] == ["acoustic"]
    assert [f["id"] for f in findings if f["kind"] == "warning"] == ["display"]
    json.dumps(scene.metadata)


def test_hard_floor_below_the_leak_mirrors_it(scene: Scene) -> None:
    import open3d as o3d

    board = next(o for o in scene.objects if o.name == "test_board")
    (leak,) = [s for s in scene.sources if s.object_id == board.instance_id]
    assert 0.5 <= leak.position[2] <= 1.0
    rc = o3d.t.geometry.RaycastingScene()
    geom_ids = [
        rc.add_triangles(o.vertices.astype(np.float32), o.triangles.astype(np.uint32))
        for o in scene.objects
    ]
    ray = np.array([[*leak.position, 0.0, 0.0, -1.0]], dtype=np.float32)
    hit = rc.cast_rays(o3d.core.Tensor(ray))
    hit_obj = scene.objects[geom_ids.index(int(hit["geometry_ids"].numpy()[0]))]
    assert hit_obj.label == "floor"
    assert float(hit["t_hit"].numpy()[0]) == pytest.approx(leak.position[2], abs=1e-5)
    (reflection,) = [f for f in scene.metadata["expected_findings"] if f["kind"] == "reflection"]
    assert reflection["object_id"] == hit_obj.instance_id
    np.testing.assert_allclose(
        reflection["position_m"], [leak.position[0], leak.position[1], -leak.position[2]]
    )
    planes = {r["label"] for r in scene.metadata["reflectors"]}
    assert planes == {"floor", "wall", "ceiling"}
    # from the capture pose facing the board, a level camera 0.7 m up (Spot's payload) sees
    # both the leak and its floor image inside the acoustic camera's 51° vertical FOV
    T = machine_room.capture_poses(scene)[0]
    eye = T[:3, 3] + [0.0, 0.0, 0.7]
    for target in (np.asarray(leak.position), np.asarray(reflection["position_m"])):
        d = target - eye
        elevation = np.degrees(np.arctan2(d[2], np.linalg.norm(d[:2])))
        assert abs(elevation) < 25.5 - 2.0


def test_faults_add_alarms_on_distinct_machines() -> None:
    base = machine_room.build(seed=2, state=1)
    s = machine_room.build(seed=2, state=1, faults=("hot_spot", "air_leak", "hot_spot", "air_leak"))
    assert s.metadata["expected_alarm_count"] == 3 + 4
    assert len({t.object_id for t in s.faults}) == 4
    assert len(s.patches) == len(base.patches) + 2
    assert len(s.sources) == len(base.sources) + 2
    for truth in s.faults:
        host = s.object(truth.object_id)
        assert host.label == "machine"
        if truth.kind == "hot_spot":
            (patch,) = [
                p for p in s.patches if p.object_id == host.instance_id and p.label == "hot_spot"
            ]
            assert host.temperature_c + patch.delta_t_c == pytest.approx(
                truth.params["temperature_c"]
            )
            assert 55.0 <= truth.params["temperature_c"] <= 85.0
        else:
            (src,) = [
                x for x in s.sources if x.object_id == host.instance_id and x.label == "air_leak"
            ]
            assert src.spl_db_at_1m == truth.params["spl_db_at_1m"] > ALARM_DB
            assert src.position == truth.position
        # the fault sits on the host's surface (within 1 cm of its bounding box)
        lo, hi = host.bounds
        assert np.all(np.asarray(truth.position) >= lo - 0.01) and np.all(
            np.asarray(truth.position) <= hi + 0.01
        )
    with pytest.raises(InputError, match="no machine left"):
        machine_room.build(faults=("hot_spot",) * 5)
    with pytest.raises(InputError, match="cannot inject"):
        machine_room.build(faults=("water_leak",))


def test_meshes_are_sound_and_room_faces_inward(scene: Scene) -> None:
    L, W, H = machine_room.MachineRoomParams().room_m
    center = np.array([L / 2, W / 2, H / 2])
    for obj in scene.objects:
        closed = _check_mesh(obj)
        if obj.label in ("floor", "wall", "ceiling"):
            assert not closed
            p = obj.vertices[obj.triangles]
            n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            assert np.all(np.einsum("ij,ij->i", n, center - p.mean(axis=1)) > 0), obj.name
        else:
            assert closed, obj.name
            lo, hi = obj.bounds
            assert np.all(lo >= -1e-9) and np.all(hi <= [L, W, H]), obj.name
    assert sum(len(o.triangles) for o in scene.objects) < 200_000


def test_route_is_clear_and_capture_poses_face_the_findings(scene: Scene) -> None:
    route = machine_room.route_waypoints(scene)
    assert route.ndim == 2 and route.shape[1] == 3 and len(route) >= 8
    assert np.all(route[:, 2] == 0.0)
    np.testing.assert_allclose(route[0], route[-1])
    # every route point and midpoint is ≥ 0.5 m from every piece of equipment's footprint
    pts = np.concatenate([route, (route[1:] + route[:-1]) / 2])[:, :2]
    for o in scene.objects:
        if o.label in ("floor", "wall", "ceiling"):
            continue
        lo, hi = o.bounds
        d = np.linalg.norm(np.maximum(np.maximum(lo[:2] - pts, pts - hi[:2]), 0.0), axis=1)
        assert d.min() > 0.5, o.name
    poses = machine_room.capture_poses(scene)
    targets = [f for f in scene.metadata["expected_findings"] if f["kind"] != "reflection"]
    assert poses.shape == (len(targets), 4, 4)
    for T, f in zip(poses, targets, strict=True):
        to = np.asarray(f["position_m"][:2]) - T[:2, 3]
        assert T[:2, 0] @ to / np.linalg.norm(to) == pytest.approx(1.0)
