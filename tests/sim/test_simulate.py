"""The simulator end to end: every scene family gives a recording that ``anomap info`` and plain
rosbags read, and the truth files agree with the data, checked from the written files only:
LiDAR returns lie on their labelled surfaces, thermal pixels read their object's temperature,
depth pixels back-project onto the object their mask names; one seed gives the same bytes; a
series has a fault-free baseline and different faults later; outputs are atomic."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from anomap.core.camera import PinholeCamera
from anomap.core.records import CameraInfoRecord, ImageRecord, ScanRecord, TransformsRecord
from anomap.core.trajectory import interpolate_poses
from anomap.core.transforms import transform_points
from anomap.errors import InputError
from anomap.io.recording import open_recording
from anomap.io.trajectory import read_tum
from anomap.sim.rigs import RigConfig
from anomap.sim.simulate import SimConfig, SimResult, series_faults, simulate
from anomap.sim.truth import read_mask, read_mesh_ply

#: A few seconds of each scene family at reduced resolution (the whole file runs in ~30 s).
RUNS: dict[str, dict[str, Any]] = {
    "machine_room": {"duration_s": 2.0},
    "plenum": {"duration_s": 3.0},
    "facade": {"duration_s": 1.5, "rig": RigConfig(rates_hz={"rgb": 2.0})},
    "furnace": {"duration_s": 1.5, "rig": RigConfig(rates_hz={"rgb": 2.0, "depth": 4.0})},
    "soffit": {"duration_s": 1.5, "rig": RigConfig(rates_hz={"rgb": 1.0, "thermal": 2.0})},
}
SCALE = 0.25


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """scene -> SimResult, simulated on first use."""
    root = tmp_path_factory.mktemp("sim")
    cache: dict[str, SimResult] = {}

    def get(scene: str) -> SimResult:
        if scene not in cache:
            cfg = SimConfig(scene=scene, scale=SCALE, **RUNS[scene])
            cache[scene] = simulate(cfg, root / scene)
        return cache[scene]

    return get


# ----------------------------------------------------------------------------------------------
# helpers reading the written files


def _tf_static(recording: Path) -> dict[str, np.ndarray]:
    with open_recording(recording) as rec:
        for msg in rec.messages(["/tf_static"]):
            assert isinstance(msg.record, TransformsRecord)
            return {t.child_frame: t.T_parent_child for t in msg.record.transforms}
    raise AssertionError("no /tf_static")


def _messages(recording: Path, topics: list[str]) -> list[Any]:
    with open_recording(recording) as rec:
        return [m.record for m in rec.messages(topics)]


def _T_map_base(truth: Path, stamps_ns: list[int]) -> np.ndarray:
    traj = read_tum(truth / "trajectory.tum")
    T, ok = interpolate_poses(traj, np.asarray(stamps_ns, dtype=np.int64))
    assert ok.all()
    return T


def _mesh_distance(truth: Path) -> Any:
    """distance(points (N, 3), instance_id) -> (N,) to that object's triangles (mesh.ply)."""
    import open3d as o3d

    V, F, ids = read_mesh_ply(truth / "mesh.ply")
    scenes: dict[int, Any] = {}

    def distance(points: np.ndarray, instance_id: int) -> np.ndarray:
        if instance_id not in scenes:
            tri = F[ids == instance_id]
            rc = o3d.t.geometry.RaycastingScene()
            rc.add_triangles(
                o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(tri.astype(np.uint32))
            )
            scenes[instance_id] = rc
        q = o3d.core.Tensor(points.astype(np.float32))
        return np.asarray(scenes[instance_id].compute_distance(q).numpy(), dtype=np.float64)

    return distance


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


# ----------------------------------------------------------------------------------------------
# every scene family


@pytest.mark.parametrize("scene", list(RUNS))
def test_recording_reads_with_anomap_info_and_rosbags(scene: str, runs: Any) -> None:
    from rosbags.highlevel import AnyReader

    from anomap.jobs.info import RecordingReport, describe_path

    result = runs(scene)
    insp = result.inspections[0]
    report = describe_path(insp.recording, rig_path=insp.rig)
    assert isinstance(report, RecordingReport)
    assert report.errors() == []
    assert report.rig is not None and report.rig.missing == []
    for sensor in report.rig.sensors:
        assert sensor.found, sensor.name
        assert sensor.T_base_sensor is not None, sensor.name
        if sensor.kind in ("rgb", "depth", "thermal", "acoustic"):
            assert sensor.camera is not None, sensor.name
    counts = {t.name: t.count for t in report.summary.topics}
    assert counts == insp.message_counts
    # plain rosbags reads and deserialises every message
    n = 0
    with AnyReader([insp.recording]) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            n += 1
    assert n == sum(insp.message_counts.values())
    # the truth folder is complete
    truth = insp.truth
    for name in ("trajectory.tum", "objects.json", "defects.json", "faults.json", "scene.json"):
        assert (truth / name).is_file(), name
    assert (result.out / "config.resolved.yaml").is_file()
    objects = json.loads((truth / "objects.json").read_text())
    assert {"instance_id", "name", "label", "temperature_c", "bounds", "material"} <= set(
        objects[0]
    )


@pytest.mark.parametrize("scene", ["machine_room", "soffit"])
def test_lidar_returns_lie_on_their_labelled_surfaces(scene: str, runs: Any) -> None:
    from anomap.sim.sensors import OS1_32, VLP16

    insp = runs(scene).inspections[0]
    topic = {"machine_room": "/ouster/points", "soffit": "/velodyne_points"}[scene]
    sigma = {"machine_room": OS1_32, "soffit": VLP16}[scene].range_sigma_m
    scans = [r for r in _messages(insp.recording, [topic]) if isinstance(r, ScanRecord)]
    assert scans
    T_base_lidar = _tf_static(insp.recording)[scans[0].frame_id]
    labels = np.load(insp.truth / "lidar_labels" / "lidar.npz")
    distance = _mesh_distance(insp.truth)
    checked = 0
    for scan in scans:
        ids = labels[str(scan.stamp_ns)]
        assert ids.shape == (len(scan.cloud),)
        assert (ids > 0).all()
        # each point is in the sensor frame at its own firing time (as the drivers publish)
        offsets_ns = np.rint(scan.cloud.fields["time_offset_s"] * 1e9).astype(np.int64)
        T = _T_map_base(insp.truth, (scan.stamp_ns + offsets_ns).tolist()) @ T_base_lidar
        p_map = transform_points(T, scan.cloud.positions)
        for instance in np.unique(ids):
            sel = ids == instance
            d = distance(p_map[sel], int(instance))
            # 3σ noise (truncated), plus < 1 mm of interpolating the 50 Hz truth trajectory
            assert d.max() <= 3.0 * sigma + 1e-3, (scan.stamp_ns, int(instance), d.max())
            checked += int(sel.sum())
    assert checked > 1000


def test_thermal_pixels_read_their_objects_temperature(runs: Any) -> None:
    from anomap.sim.sensors import A70
    from anomap.sim.sensors.thermal import KELVIN_OFFSET, apparent_temperature_k

    insp = runs("machine_room").inspections[0]
    objects = {o["instance_id"]: o for o in json.loads((insp.truth / "objects.json").read_text())}
    scene = json.loads((insp.truth / "scene.json").read_text())
    patched = {p["object_id"] for p in scene["patches"]}
    t_refl_k = scene["reflected_temperature_c"] + KELVIN_OFFSET
    images = _messages(insp.recording, ["/thermal/image_raw"])
    assert images
    checked = 0
    for image in images:
        assert isinstance(image, ImageRecord) and image.encoding == "16UC1"
        mask = read_mask(insp.truth / "masks" / "thermal" / f"{image.stamp_ns}.png")
        assert mask.shape == image.pixels.shape
        t_k = image.pixels.astype(np.float64) / 100.0
        for instance in np.unique(mask):
            if instance == 0 or int(instance) in patched:
                continue
            obj = objects[int(instance)]
            eps = obj["material"]["emissivity"]
            if eps < 0.9:
                continue
            expected = float(
                apparent_temperature_k(obj["temperature_c"] + KELVIN_OFFSET, eps, t_refl_k)
            )
            err = t_k[mask == instance] - expected
            # NETD noise truncated at 3σ, plus the 0.01 K quantisation
            assert np.abs(err).max() <= 3.0 * A70.netd_k + 0.006, (obj["name"], err.max())
            # and an ε ≈ 1 surface reads its own temperature to within the reflected share
            assert abs(expected - (obj["temperature_c"] + KELVIN_OFFSET)) < 0.1 * (1 - eps) * 100
            checked += err.size
    assert checked > 1000


def test_depth_pixels_back_project_onto_their_masked_object(runs: Any) -> None:
    from anomap.sim.sensors import L515

    insp = runs("plenum").inspections[0]
    records = _messages(
        insp.recording, ["/camera/depth/image_rect_raw", "/camera/depth/camera_info"]
    )
    infos = {r.stamp_ns: r for r in records if isinstance(r, CameraInfoRecord)}
    images = [r for r in records if isinstance(r, ImageRecord)]
    assert images
    T_base_cam = _tf_static(insp.recording)[images[0].frame_id]
    T_map_base = _T_map_base(insp.truth, [im.stamp_ns for im in images])
    distance = _mesh_distance(insp.truth)
    checked = 0
    for image, T in zip(images, T_map_base, strict=True):
        camera = PinholeCamera.from_camera_info(infos[image.stamp_ns])
        mask = read_mask(insp.truth / "masks" / "depth" / f"{image.stamp_ns}.png")
        depth_m = image.pixels.astype(np.float64) / 1000.0
        v, u = np.nonzero(depth_m > 0)
        rays, ok = camera.unproject(np.stack([u, v], axis=1).astype(np.float64))
        assert ok.all()
        p_cam = rays * (depth_m[v, u] / rays[:, 2])[:, None]
        p_map = transform_points(T @ T_base_cam, p_cam)
        ids = mask[v, u]
        assert (ids > 0).all()  # a return always has an object
        r = np.linalg.norm(p_cam, axis=1)
        # range noise within 3σ(r), plus the 0.5 mm rounding of the 16UC1 millimetres
        tol = 3.0 * L515.sigma_m(r) + 0.0005 * r / p_cam[:, 2] + 1e-5
        for instance in np.unique(ids):
            sel = ids == instance
            d = distance(p_map[sel], int(instance))
            assert (d <= tol[sel]).all(), (int(instance), float((d - tol[sel]).max()))
            checked += int(sel.sum())
    assert checked > 500


def test_truth_trajectory_is_the_odometry(runs: Any) -> None:
    insp = runs("machine_room").inspections[0]
    odom = _messages(insp.recording, ["/odom"])
    T_truth = _T_map_base(insp.truth, [o.stamp_ns for o in odom])
    for o, T in zip(odom, T_truth, strict=True):
        assert o.parent_frame == "odom" and o.child_frame == "base_link"
        assert np.allclose(o.T_parent_child, T, atol=1e-9)


def test_acoustic_peaks_and_scene_truth(runs: Any) -> None:
    insp = runs("machine_room").inspections[0]
    peaks = json.loads((insp.truth / "acoustic_peaks.json").read_text())["acoustic"]
    assert len(peaks) == insp.message_counts["/acoustic/spl"]
    kinds = {p["kind"] for frame in peaks for p in frame["peaks"]}
    assert kinds <= {"direct", "reflection"} and "direct" in kinds
    scene = json.loads((insp.truth / "scene.json").read_text())
    assert scene["metadata"]["expected_alarm_count"] == 3
    assert scene["state"] == 0 and scene["seed"] == 0


# ----------------------------------------------------------------------------------------------
# determinism, series, atomic output


def test_one_seed_gives_the_same_bytes(tmp_path: Path) -> None:
    cfg = SimConfig(scene="machine_room", duration_s=0.6, scale=SCALE)
    a = simulate(cfg, tmp_path / "a")
    b = simulate(cfg, tmp_path / "b")
    da, db = _digest(a.out), _digest(b.out)
    assert da == db
    assert any(k.startswith("recording/") for k in da)
    c = simulate(cfg.model_copy(update={"seed": 1}), tmp_path / "c")
    rec = [k for k in da if k.startswith("recording/") and k.endswith(".db3")]
    assert _digest(c.out)[rec[0]] != da[rec[0]]


def test_series_has_a_baseline_and_different_faults_later(tmp_path: Path) -> None:
    cfg = SimConfig(scene="plenum", series=3, duration_s=1.5, scale=SCALE)
    result = simulate(cfg, tmp_path / "series")
    assert [r.folder.name for r in result.inspections] == [
        "inspection_00",
        "inspection_01",
        "inspection_02",
    ]
    faults = [json.loads((r.truth / "faults.json").read_text()) for r in result.inspections]
    assert faults[0] == []
    assert faults[1] and faults[2]
    assert faults[1] != faults[2]
    scenes = [json.loads((r.truth / "scene.json").read_text()) for r in result.inspections]
    assert [s["state"] for s in scenes] == [0, 1, 2]
    requested = [tuple(s["faults_requested"]) for s in scenes]
    assert requested == [r.faults for r in result.inspections]
    assert requested[0] == () and requested[1] != requested[2]
    for r in result.inspections:
        assert r.recording.is_dir() and r.rig.is_file()
    # a week apart, each its own recording
    t0 = [read_tum(r.truth / "trajectory.tum").stamps_ns[0] for r in result.inspections]
    assert np.diff(t0).tolist() == [7 * 24 * 3600 * 10**9] * 2
    assert (result.out / "config.resolved.yaml").is_file()


def test_series_faults_cycle_through_combinations() -> None:
    cfg = SimConfig(scene="plenum", series=5, faults=("foreign_object", "water_leak_partial"))
    assert series_faults(cfg, ()) == [
        (),
        ("foreign_object",),
        ("water_leak_partial",),
        ("foreign_object", "water_leak_partial"),
        ("foreign_object",),
    ]
    one = SimConfig(scene="plenum", faults=("foreign_object",))
    assert series_faults(one, ()) == [("foreign_object",)]
    drawn = series_faults(SimConfig(scene="plenum", series=3), ("a", "b", "c"))
    assert drawn[0] == () and all(len(f) == 1 for f in drawn[1:]) and drawn[1] != drawn[2]


def test_existing_output_is_refused_then_replaced(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    cfg = SimConfig(scene="machine_room", duration_s=0.3, scale=SCALE)
    with pytest.raises(InputError, match="exists already; pass --overwrite"):
        simulate(cfg, out)
    assert (out / "keep.txt").is_file()
    simulate(cfg, out, overwrite=True)
    assert not (out / "keep.txt").exists() and (out / "recording").is_dir()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_an_interrupted_run_leaves_nothing(tmp_path: Path) -> None:
    def interrupt(done: int, total: int | None) -> None:
        if done > 50:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        simulate(
            SimConfig(scene="machine_room", duration_s=1.0, scale=SCALE),
            tmp_path / "o",
            progress=interrupt,
        )
    assert list(tmp_path.iterdir()) == []


def test_bad_inputs_name_the_choices(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="unknown scene 'plenm' \\(did you mean 'plenum'\\?\\)"):
        simulate(SimConfig(scene="plenm"), tmp_path / "x")
    with pytest.raises(InputError, match="its fault kinds are: hot_spot, air_leak"):
        simulate(SimConfig(scene="machine_room", faults=("spall",)), tmp_path / "x")
    with pytest.raises(InputError, match="unknown sensor"):
        simulate(SimConfig(scene="machine_room", sensors=("sonar",)), tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_default_run_length_per_scene() -> None:
    from anomap.sim.simulate import plan_inspection, resolve_config

    # The furnace's whole survey is a 31 min flight: its default run is the first minute.
    furnace = resolve_config(SimConfig(scene="furnace"))
    assert furnace.duration_s == 60.0
    plan = plan_inspection(furnace, 0, ())
    assert plan.duration_ns == 60 * 10**9 < plan.platform.duration_s * 1e9
    assert resolve_config(SimConfig(scene="furnace", duration_s=5.0)).duration_s == 5.0
    # The others record their whole route.
    assert resolve_config(SimConfig(scene="machine_room")).duration_s is None
