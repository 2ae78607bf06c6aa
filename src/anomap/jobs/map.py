"""``anomap map``: a recording to a refined trajectory, a dense map and its quality.

The mapping workflow of Charron et al. (Fig. 2): online odometry, offline refinement, a high-rate
refined trajectory, and a map generated from it, decoupled from the odometry::

    run_mapping(Path("rec"), Path("rig.yaml"), Path("out"))

writes ``out/trajectory.tum`` (base_link in the map frame, at the sweep stamps), ``out/map.ply``
(points with ``scan_count``, ``intensity``, ``normals``), ``out/quality.json`` (map quality
without ground truth; ATE/RPE with ``truth``; what the run did) and ``out/config.resolved.yaml``.
Everything is written into a staging folder beside ``out`` and moved in at the end, so a run that
stops (odometry lost) leaves ``out`` as it was.

The map frame is the base frame at the first sweep, levelled by gravity when there is an IMU
(z up, REP 103). With ``poses: recording`` it is the frame the recording's poses are in.

On two cores or more (``parallel``) the LiDAR map pass is split by sweeps: a worker process,
started before the odometry, maps the later sweeps while this one maps the first, and their voxel
sums are merged (the same map; docs/performance.md).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.config.loading import load_model
from anomap.core.background import Worker
from anomap.core.pointcloud import PointCloud
from anomap.core.recording import Recording
from anomap.core.records import ImageRecord, ImuRecord, ScanRecord
from anomap.core.timing import StepClock
from anomap.core.trajectory import Trajectory, interpolate_poses
from anomap.core.transforms import invert_T
from anomap.errors import CalibrationError, DataQualityWarning, InputError, MappingError, RigError
from anomap.io.atomic import staged_output_dir
from anomap.io.frame_check import DroppedFrames, FrameSpec, frame_problem
from anomap.io.jsonfile import write_json
from anomap.io.pointcloud import write_point_cloud
from anomap.io.recording import open_recording
from anomap.io.trajectory import read_tum, write_tum
from anomap.io.yamlfile import save_yaml
from anomap.mapping.config import MapConfig, MapJobConfig
from anomap.mapping.keyframes import Keyframe
from anomap.mapping.loop_closure import resolve_loop_config
from anomap.mapping.map_builder import VoxelMap, VoxelPart, deskew_points, range_mask
from anomap.mapping.metrics import ate, rpe
from anomap.mapping.odometry import run_lidar_odometry
from anomap.mapping.pose_graph import apply_keyframe_corrections
from anomap.mapping.quality import map_quality
from anomap.mapping.recorded_poses import recorded_trajectory
from anomap.mapping.refinement import refine_keyframes
from anomap.mapping.rgbd_odometry import add_depth_frames, run_rgbd_odometry
from anomap.rig.model import Rig, load_rig
from anomap.rig.resolution import RigResolution, SensorResolution, resolve_rig

FloatArray = NDArray[np.float64]

#: ``(stage, done, total)``; stages: "rig", "odometry", "refinement", "map".
MappingProgress = Callable[[str, int, int | None], None]

OUTPUT_FILES = ("trajectory.tum", "map.ply", "quality.json", "config.resolved.yaml")

_NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class SensorTrack:
    """A sensor's odometry, whatever made it (LiDAR, RGB-D, or the recording).

    stamps_ns: (S,) sensor stamps; T_world_sensor: (S, 4, 4) in the ``world`` frame (the
    odometry's start, or the recording's frame); keyframes: pose-graph nodes (may be empty).
    """

    sensor: SensorResolution
    stamps_ns: NDArray[np.int64]
    T_world_sensor: FloatArray
    R_level_world: FloatArray | None  # gravity levelling of ``world``; None: not known
    keyframes: tuple[Keyframe, ...]
    frame_id: str
    source: str
    stats: dict[str, Any] = field(default_factory=dict)
    resolved: dict[str, Any] = field(default_factory=dict)
    dropped: DroppedFrames = field(default_factory=DroppedFrames)


@dataclass(frozen=True, slots=True)
class MappingResult:
    """What a mapping run produced (the files are in ``out_dir``)."""

    out_dir: Path
    trajectory: Trajectory
    map_points: int
    quality: dict[str, Any]
    config: MapJobConfig
    recording_duration_s: float
    seconds: float
    #: depth and colour frames the mapping left out, per topic and reason
    dropped_frames: DroppedFrames = field(default_factory=DroppedFrames)

    @property
    def real_time_factor(self) -> float:
        """Recording time / processing time (> 1: faster than the recording)."""
        return self.recording_duration_s / max(self.seconds, 1e-9)

    def text(self) -> str:
        """What ``anomap map`` prints: the run, then the map's surface thickness and, with a
        ground truth, ATE and RPE."""
        run = self.quality["run"]
        lines = [
            f"{self.out_dir}: {len(self.trajectory)} poses ({run['poses']}), "
            f"{self.map_points} map points, {run['refinement'].get('loop_closures', 0)} loop "
            f"closures; {self.recording_duration_s:.1f} s of recording in {self.seconds:.1f} s "
            f"(real-time factor {self.real_time_factor:.2f})"
        ]
        thickness = self.quality["map"]["surface_thickness"].get("mean_m")
        if thickness is not None:
            lines.append(f"  surface thickness {100 * thickness:.2f} cm (mean, largest planes)")
        trajectory = self.quality.get("trajectory")
        if trajectory is not None:
            ate_m = trajectory["ate"]["ate_m"]
            rpe_m = trajectory["rpe"]["translation_m"]["rmse"]
            lines.append(
                f"  ATE {100 * ate_m:.2f} cm (RMSE, SE(3)-aligned), RPE {100 * rpe_m:.2f} cm / m"
            )
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        """The run as JSON: the output folder, the counts and times, and quality.json."""
        return {
            "out_dir": str(self.out_dir),
            "poses": len(self.trajectory),
            "map_points": self.map_points,
            "recording_duration_s": self.recording_duration_s,
            "seconds": self.seconds,
            "real_time_factor": self.real_time_factor,
            "quality": self.quality,
            "dropped_frames": self.dropped_frames.to_json(),
        }


# --------------------------------------------------------------------------------------------
# the job


def run_mapping(
    recording_path: Path | str,
    rig: Rig | Path | str,
    out_dir: Path | str,
    *,
    config: MapJobConfig | None = None,
    truth_path: Path | str | None = None,
    progress: MappingProgress | None = None,
    parallel: bool = True,
    worker: Worker | None = None,
) -> MappingResult:
    """Map a recording (see the module doc); raises MappingError when the odometry is lost.

    parallel: the map pass (pass 2) over the LiDAR sweeps on two cores, the later part in a
    worker process started before the odometry (so that its start overlaps it); the map is the
    same. worker: that process, given by a caller that uses it afterwards (``anomap inspect``);
    else one is started here and closed at the end.
    """
    with contextlib.ExitStack() as stack:
        return _run_mapping(
            recording_path, rig, out_dir, config, truth_path, progress, parallel, worker, stack
        )


def _run_mapping(
    recording_path: Path | str,
    rig: Rig | Path | str,
    out_dir: Path | str,
    config: MapJobConfig | None,
    truth_path: Path | str | None,
    progress: MappingProgress | None,
    parallel: bool,
    worker: Worker | None,
    stack: contextlib.ExitStack,
) -> MappingResult:
    started = time.perf_counter()
    config = config or MapJobConfig()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        msg = f"--out {out} is a file; give a folder for the map outputs"
        raise InputError(msg)
    truth = _read_truth(truth_path)
    clock = StepClock()
    with open_recording(recording_path) as recording:
        # 1. the rig checked against the recording: which sensors, with which extrinsics
        resolution = _resolve(recording, rig, progress)
        source = choose_pose_source(config, resolution)
        if worker is None and parallel and source == "lidar":
            worker = stack.enter_context(Worker(*_WORKER_IMPORTS))
        clock.lap("rig")
        # 2. online odometry (or the recording's own poses), pass 1 over the recording
        track = _track(recording, resolution, source, config, progress)
        clock.lap("odometry")
        # 3. offline refinement: loop closures verified by registration, pose-graph optimisation
        T_map_sensor, refinement = _refine(track, config, progress)
        clock.lap("refinement")
        # 4. the high-rate refined trajectory of base_link, at the sensor stamps
        T_base_sensor = _extrinsics(track.sensor)
        trajectory = Trajectory(
            track.stamps_ns,
            T_map_sensor @ invert_T(T_base_sensor),
            track.frame_id,
            resolution.base_frame,
        )
        sensor_trajectory = Trajectory(track.stamps_ns, T_map_sensor, track.frame_id, "sensor")
        # 5. the dense map from every sweep at the refined poses, pass 2
        map_dropped = DroppedFrames()
        cloud = _build_map(
            recording,
            resolution,
            track,
            sensor_trajectory,
            config,
            progress,
            map_dropped,
            worker if parallel else None,
        )
        clock.lap("map")
    # both passes read the same depth frames: each frame counts once
    dropped = track.dropped.merged(map_dropped)
    for topic in dropped.topics():
        dropped.warn(topic, _sensor_name(resolution, topic))
    if len(cloud) == 0:
        msg = "the map is empty: no return passed the map's range and crop filters; check map.*"
        raise MappingError(msg)
    # 6. map quality without ground truth, and ATE/RPE against the truth when given
    quality = _quality(cloud, trajectory, truth, config)
    clock.lap("quality")
    duration_s = _duration_s(track.stamps_ns)
    seconds = time.perf_counter() - started
    quality["run"] = {
        "poses": track.source,
        "sensor": track.sensor.name,
        "recording_duration_s": round(duration_s, 3),
        "seconds": round(seconds, 3),
        "real_time_factor": round(duration_s / max(seconds, 1e-9), 3),
        "odometry": track.stats,
        "refinement": refinement,
        "map_points": len(cloud),
        "stage_seconds": clock.laps,
        "dropped_frames": dropped.to_json(),
    }
    resolved = _resolved_config(config, track)
    # 7. outputs: staged beside the folder, moved in complete
    _write_outputs(out, trajectory, cloud, quality, resolved)
    return MappingResult(
        out, trajectory, len(cloud), quality, resolved, duration_s, seconds, dropped
    )


#: ``anomap map``'s name for :func:`run_mapping` (every job is ``run_<job>``).
run_map = run_mapping


def config_from_options(data: dict[str, Any], *, source: str, poses: str = "auto") -> MapJobConfig:
    """The job's configuration from a settings file's ``data`` and ``anomap map``'s options: an
    explicit ``--poses`` wins over the file's. Raises InputError naming a wrong key."""
    data = dict(data)
    if poses != "auto" or "poses" not in data:
        data["poses"] = poses
    return load_model(MapJobConfig, data, source=source, error=InputError)


# --------------------------------------------------------------------------------------------
# steps


def _read_truth(truth_path: Path | str | None) -> Trajectory | None:
    if truth_path is None:
        return None

    return read_tum(truth_path)


def _resolve(
    recording: Recording, rig: Rig | Path | str, progress: MappingProgress | None
) -> RigResolution:
    rig_model = rig if isinstance(rig, Rig) else load_rig(rig)
    report = None if progress is None else (lambda d, t: progress("rig", d, t))
    resolution = resolve_rig(recording, rig_model, progress=report)
    # the checks of `anomap info --rig`, worded as it words them: past a missing topic or a
    # bad first image the run would stop later on a symptom ("no depth sensor"), or not at all
    resolution.raise_errors()
    return resolution


#: ``auto`` takes the recording's poses over RGB-D odometry when the robot's pose stream has
#: this many times more messages than the depth camera has frames: the camera captures at stops
#: (stop-and-capture, STF-Inspector: 8 frames against 1300 odometry messages), with gaps that
#: frame-to-frame odometry cannot bridge. A continuous depth stream (10 Hz against 50 Hz
#: odometry) stays with RGB-D odometry.
_SPARSE_DEPTH_RATIO = 20


def choose_pose_source(config: MapJobConfig, resolution: RigResolution) -> str:
    """``lidar``, ``rgbd`` or ``recording``: the config's choice, or for ``auto`` the first the
    rig can serve (a LiDAR, else a depth camera streaming continuously, else the recording's
    poses)."""
    counts: dict[str, int] = {}
    for s in resolution.sensors:
        if s.found and s.count > 0:
            counts[s.kind] = max(counts.get(s.kind, 0), s.count)
    if config.poses != "auto":
        return config.poses
    if "lidar" in counts:
        return "lidar"
    if "depth" in counts:
        if counts.get("odometry", 0) > _SPARSE_DEPTH_RATIO * counts["depth"]:
            return "recording"
        return "rgbd"
    return "recording"


def _sensor(
    resolution: RigResolution, kind: str, *, required: bool = True
) -> SensorResolution | None:
    """The first sensor of ``kind`` that the recording has; RigError if required and missing."""
    sensors = [s for s in resolution.sensors if s.kind == kind]
    usable = [s for s in sensors if s.found and s.count > 0]
    if usable:
        sensor = usable[0]
        errors = [p.message for p in sensor.problems if p.severity == "error"]
        if errors:
            raise RigError(errors[0])
        return sensor
    if not required:
        return None
    if sensors:
        problems = [p.message for s in sensors for p in s.problems]
        detail = problems[0] if problems else f"topic {sensors[0].topic} has no messages"
        msg = f"the {kind} sensor cannot be used: {detail}"
    else:
        msg = f"the rig has no {kind} sensor; add one, or choose another --poses"
    raise RigError(msg)


def _extrinsics(sensor: SensorResolution) -> FloatArray:
    if sensor.T_base_sensor is None:
        msg = (
            f"sensor {sensor.name!r} has no extrinsics: its frame {sensor.frame_id!r} does not "
            f"connect to the base frame in /tf_static; give sensors.{sensor.name}.extrinsics"
        )
        raise CalibrationError(msg)
    return sensor.T_base_sensor


def _stage(
    progress: MappingProgress | None, stage: str
) -> Callable[[int, int | None], None] | None:
    if progress is None:
        return None
    return lambda done, total: progress(stage, done, total)


def _track(
    recording: Recording,
    resolution: RigResolution,
    source: str,
    config: MapJobConfig,
    progress: MappingProgress | None,
) -> SensorTrack:
    if source == "lidar":
        return _lidar_track(recording, resolution, config, progress)
    if source == "rgbd":
        return _rgbd_track(recording, resolution, config, progress)
    return _recording_track(recording, resolution, config, progress)


def _lidar_track(
    recording: Recording,
    resolution: RigResolution,
    config: MapJobConfig,
    progress: MappingProgress | None,
) -> SensorTrack:
    import warnings

    lidar = _sensor(resolution, "lidar")
    assert lidar is not None
    imu = _sensor(resolution, "imu", required=False)
    T_base_imu = imu.T_base_sensor if imu is not None else None
    if imu is not None and imu.T_base_sensor is None:
        warnings.warn(
            f"IMU {imu.name!r} has no extrinsics; it is not used (give sensors.{imu.name}"
            ".extrinsics)",
            DataQualityWarning,
            stacklevel=3,
        )
    topics = [lidar.topic] + ([imu.topic] if T_base_imu is not None and imu is not None else [])
    records = _records(recording, topics, ScanRecord | ImuRecord)
    result = run_lidar_odometry(
        records,
        config=config.lidar_odometry,
        keyframe_config=config.keyframes,
        T_base_lidar=_extrinsics(lidar),
        T_base_imu=T_base_imu,
        progress=_stage(progress, "odometry"),
        total_scans=lidar.count,
    )
    return SensorTrack(
        sensor=lidar,
        stamps_ns=result.stamps_ns,
        T_world_sensor=result.T_odom_lidar,
        R_level_world=result.R_level_odom if result.stats.imu_used else None,
        keyframes=result.keyframes,
        frame_id="map",
        source="lidar",
        stats=result.stats.to_json() | {"keyframes": len(result.keyframes)},
        resolved={"lidar_odometry": result.config, "keyframes": result.keyframe_config},
    )


def _rgbd_track(
    recording: Recording,
    resolution: RigResolution,
    config: MapJobConfig,
    progress: MappingProgress | None,
) -> SensorTrack:
    depth = _sensor(resolution, "depth")
    assert depth is not None
    color = _sensor(resolution, "rgb", required=False)
    if depth.camera is None:
        msg = (
            f"depth camera {depth.name!r} has no intrinsics; add camera_info_topic or "
            f"intrinsics to sensors.{depth.name}"
        )
        raise CalibrationError(msg)
    cameras = [depth] + ([color] if color is not None else [])
    dropped = DroppedFrames()
    result = run_rgbd_odometry(
        _checked_images(recording, cameras, dropped, config.max_dropped_fraction),
        depth_topic_frame=depth.frame_id or "",
        depth_camera=depth.camera,
        depth_units=_depth_units(resolution, depth),
        color_frame=color.frame_id if color is not None else None,
        color_camera=color.camera if color is not None else None,
        T_depth_color=_depth_from_color(depth, color),
        config=config.rgbd_odometry,
        keyframe_config=config.keyframes,
        progress=_stage(progress, "odometry"),
        total_frames=depth.count,
    )
    return SensorTrack(
        sensor=depth,
        stamps_ns=result.stamps_ns,
        T_world_sensor=result.T_odom_camera,
        R_level_world=None,
        keyframes=result.keyframes,
        frame_id="map",
        source="rgbd",
        stats=result.stats,
        resolved={"keyframes": result.keyframe_config},
        dropped=dropped,
    )


def _depth_units(resolution: RigResolution, depth: SensorResolution) -> str:
    return "m" if depth.encoding in ("32FC1", "64FC1") else "mm"


def _depth_from_color(depth: SensorResolution, color: SensorResolution | None) -> FloatArray | None:
    if color is None or color.T_base_sensor is None or depth.T_base_sensor is None:
        return None
    out: FloatArray = invert_T(depth.T_base_sensor) @ color.T_base_sensor
    return out


def _recording_track(
    recording: Recording,
    resolution: RigResolution,
    config: MapJobConfig,
    progress: MappingProgress | None,
) -> SensorTrack:
    sensor = _sensor(resolution, "lidar", required=False) or _sensor(
        resolution, "depth", required=False
    )
    if sensor is None:
        # name the map sensor the rig has (whose topic is empty), not a kind it never had
        kinds = [k for k in ("lidar", "depth") if any(s.kind == k for s in resolution.sensors)]
        if kinds:
            _sensor(resolution, kinds[0])
        msg = (
            "the rig has no lidar or depth sensor to build the map from; add one to the rig "
            "(docs/rig.md)"
        )
        raise RigError(msg)
    odometry = _sensor(resolution, "odometry", required=False)
    cfg = config.recording_poses
    topic = cfg.topic or (odometry.topic if odometry is not None else None)
    topics = [topic] if topic is not None else ["/tf_static", "/tf"]
    T_base_sensor = _extrinsics(sensor)
    base = recorded_trajectory(
        _records(recording, topics, object),
        base_frame=resolution.base_frame,
        parent_frame=cfg.parent_frame,
        from_tf=topic is None,
    )
    stamps = _sensor_stamps(recording, sensor)

    _, ok = interpolate_poses(
        base, stamps, max_gap_ns=round(cfg.max_gap_s * _NS), extrapolate_ns=round(0.05 * _NS)
    )
    if not bool(ok.any()):
        msg = (
            f"the recording's poses ({base.frame_id} -> {base.child_frame}, "
            f"{len(base)} poses) do not cover any {sensor.name} stamp; check the topic"
        )
        raise MappingError(msg)
    # the track at the sensor's stamps (the map is built at them) *and* at every recorded pose:
    # other cameras fire between the sensor's frames (stop-and-capture: 0.2 s after the depth
    # frame, 3.5 s between captures), and their labeling needs the poses in between
    track_stamps = np.union1d(stamps[ok], base.stamps_ns)
    T_track, _ = interpolate_poses(base, track_stamps, extrapolate_ns=round(0.05 * _NS))
    n_frames = int(ok.sum())
    return SensorTrack(
        sensor=sensor,
        stamps_ns=track_stamps,
        T_world_sensor=T_track @ T_base_sensor,
        R_level_world=np.eye(3),  # the recording's frames are z up (REP 103)
        keyframes=(),
        frame_id=base.frame_id,
        source="recording",
        stats={
            "poses": len(base),
            "frames": n_frames,
            "frames_without_pose": int((~ok).sum()),
        },
    )


def _sensor_stamps(recording: Recording, sensor: SensorResolution) -> NDArray[np.int64]:
    stamps = sorted({e.stamp_ns for e in recording.scan_stamps([sensor.topic])})
    return np.asarray(stamps, dtype=np.int64)


def _checked_images(
    recording: Recording,
    cameras: list[SensorResolution],
    dropped: DroppedFrames,
    max_fraction: float,
) -> Iterator[ImageRecord]:
    """The cameras' images, each checked as it streams (anomap.io.frame_check): a frame of
    another size or encoding than the first, or with inf pixels (NaN is a depth camera's "no
    return"), is dropped and counted in ``dropped``; InputError once more than
    ``max_fraction`` of a topic's frames are bad."""
    specs = {c.topic: FrameSpec.of(c.kind, camera=c.camera, encoding=c.encoding) for c in cameras}
    totals = {c.topic: c.count for c in cameras}
    for message in recording.messages([c.topic for c in cameras]):
        record = message.record
        spec = specs.get(message.topic)
        if spec is None or not isinstance(record, ImageRecord):
            continue
        dropped.seen(message.topic)
        reason = frame_problem(record, spec)
        if reason is None:
            yield record
            continue
        dropped.drop(message.topic, reason)
        dropped.check(message.topic, max_fraction, total=totals[message.topic])
    for topic in specs:
        dropped.check(topic, max_fraction)


def _sensor_name(resolution: RigResolution, topic: str) -> str:
    return next((s.name for s in resolution.sensors if s.topic == topic), topic)


def _records(recording: Recording, topics: list[str], kind: Any) -> Iterator[Any]:
    available = recording.topics()
    for message in recording.messages([t for t in topics if t in available]):
        if kind is object or isinstance(message.record, kind):
            yield message.record


def _refine(
    track: SensorTrack, config: MapJobConfig, progress: MappingProgress | None
) -> tuple[FloatArray, dict[str, Any]]:
    """Sensor poses ``T_map_sensor`` (S, 4, 4) after refinement, and what it did."""
    T_map_world = _map_from_world(track)
    T_map_sensor = T_map_world @ track.T_world_sensor
    if not config.refine or len(track.keyframes) < 3:
        return T_map_sensor, {"enabled": False}
    kf_resolved = track.resolved["keyframes"]
    lidar_cfg = track.resolved.get("lidar_odometry")
    max_range = float(lidar_cfg.max_range_m) if lidar_cfg is not None else 10.0
    loop_cfg = resolve_loop_config(
        config.loop_closure,
        keyframe_distance_m=float(kf_resolved.distance_m),
        submap_voxel_m=float(kf_resolved.submap_voxel_m),
        max_range_m=max_range,
    )
    track.resolved["loop_closure"] = loop_cfg
    kf_stamps = np.array([kf.stamp_ns for kf in track.keyframes], dtype=np.int64)
    T_map_kf = T_map_world @ np.stack([kf.T_odom_sensor for kf in track.keyframes])
    # the map is levelled (by gravity, or as the base frame at the start is)
    R_level_map = np.eye(3)
    result = refine_keyframes(
        track.keyframes,
        T_map_kf,
        R_level_map,
        loop_config=loop_cfg,
        graph_config=config.pose_graph,
        submap_voxel_m=float(kf_resolved.submap_voxel_m),
        use_scan_context=track.source == "lidar",
        progress=_stage(progress, "refinement"),
    )
    refined = apply_keyframe_corrections(
        track.stamps_ns, T_map_sensor, kf_stamps, T_map_kf, result.T_world_kf
    )
    return refined, result.to_json() | {
        "enabled": True,
        "closures": [c.to_json() for c in result.closures],
    }


def _map_from_world(track: SensorTrack) -> FloatArray:
    """``T_map_world``: the map is the base frame at the first stamp, levelled by gravity (taken
    as level without an IMU)."""
    if track.source == "recording":
        return np.eye(4)
    T_base_sensor = _extrinsics(track.sensor)
    T_world_base0 = track.T_world_sensor[0] @ invert_T(T_base_sensor)
    if track.R_level_world is None:
        return invert_T(T_world_base0)
    T_map_world = np.eye(4)
    T_map_world[:3, :3] = track.R_level_world
    # the first base position at the origin
    T_map_world[:3, 3] = -(track.R_level_world @ T_world_base0[:3, 3])
    # keep the base's heading: levelling only (yaw of the levelled first base pose removed)
    R_map_base0 = track.R_level_world @ T_world_base0[:3, :3]
    yaw = float(np.arctan2(R_map_base0[1, 0], R_map_base0[0, 0]))
    c, s = np.cos(-yaw), np.sin(-yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T_yaw = np.eye(4)
    T_yaw[:3, :3] = Rz
    out: FloatArray = T_yaw @ T_map_world
    return out


def _build_map(
    recording: Recording,
    resolution: RigResolution,
    track: SensorTrack,
    trajectory: Trajectory,
    config: MapJobConfig,
    progress: MappingProgress | None,
    dropped: DroppedFrames,
    worker: Worker | None = None,
) -> PointCloud:
    cfg = config.map
    voxels = VoxelMap(cfg.voxel_size_m)
    report = _stage(progress, "map")
    sensor = track.sensor
    total = sensor.count
    if sensor.kind == "depth":
        add_depth_frames(
            voxels,
            _checked_images(recording, [sensor], dropped, config.max_dropped_fraction),
            trajectory=trajectory,
            camera=sensor.camera,
            depth_units=_depth_units(resolution, sensor),
            config=cfg,
            odometry_config=config.rgbd_odometry,
            progress=report,
            total=total,
        )
        return voxels.to_cloud(cfg)
    lidar_cfg = track.resolved.get("lidar_odometry")
    max_range = cfg.max_range_m or (lidar_cfg.max_range_m if lidar_cfg is not None else None)
    period = int(np.median(np.diff(track.stamps_ns))) if track.stamps_ns.size > 1 else _NS // 10
    sweeps = _Sweeps(sensor.topic, track.stamps_ns, trajectory, cfg, max_range, period)
    # two cores: the sweeps from `split` on in the worker (it reads the recording on its own,
    # decoding the sweeps before `split` too, so it takes fewer), the first ones here
    split = round(_MAIN_SHARE * total) if total is not None else 0
    if worker is None or not worker.parallel or split < _MIN_SPLIT_SWEEPS:
        _add_sweeps(voxels, recording, sweeps, 0, None, report, total)
        return voxels.to_cloud(cfg)
    later = worker.submit(_map_part, recording.path, sweeps, split, voxels.voxel_m)
    _add_sweeps(voxels, recording, sweeps, 0, split, report, total)
    voxels.merge(later())
    return voxels.to_cloud(cfg)


#: The modules a map-pass worker imports while the odometry runs.
_WORKER_IMPORTS = ("anomap.jobs.map",)
#: The share of the sweeps the main process maps when the map pass runs on two cores: the
#: worker also decodes the sweeps it skips (~1/6 of a sweep's cost), so it takes fewer.
_MAIN_SHARE = 0.55
#: Fewer sweeps than this are mapped in one process (a worker would not pay back its transfer).
_MIN_SPLIT_SWEEPS = 20


@dataclass(frozen=True, slots=True)
class _Sweeps:
    """What the map pass needs of the run to map LiDAR sweeps (pickles, for a worker)."""

    topic: str
    stamps_ns: NDArray[np.int64]  # the sweeps the odometry posed
    trajectory: Trajectory  # refined sensor poses
    config: MapConfig
    max_range_m: float | None
    period_ns: int


def _map_part(recording_path: Path, sweeps: _Sweeps, start: int, voxel_m: float) -> VoxelPart:
    """In the worker: the sweeps from index ``start`` on, mapped on their own."""
    voxels = VoxelMap(voxel_m)
    with open_recording(recording_path) as recording:
        _add_sweeps(voxels, recording, sweeps, start, None, None, None)
    return voxels.part()


def _add_sweeps(
    voxels: VoxelMap,
    recording: Recording,
    sweeps: _Sweeps,
    start: int,
    stop: int | None,
    report: Callable[[int, int | None], None] | None,
    total: int | None,
) -> None:
    """The topic's sweeps ``start <= index < stop`` (in log order) added to ``voxels``."""
    cfg = sweeps.config
    posed = set(sweeps.stamps_ns.tolist())
    period = sweeps.period_ns
    max_range = sweeps.max_range_m
    trajectory = sweeps.trajectory
    for n, scan in enumerate(_records(recording, [sweeps.topic], ScanRecord)):
        if stop is not None and n >= stop:
            break
        if report is not None:
            report(n, total)
        if n < start or scan.stamp_ns not in posed:
            continue  # another process's sweep, or one the odometry skipped
        cloud = scan.cloud
        keep = range_mask(cloud.positions, min_m=cfg.min_range_m, max_m=max_range)
        if not bool(keep.any()):
            continue
        points = cloud.positions[keep]
        offsets = cloud.fields.get("time_offset_s")
        times = np.full(points.shape[0], scan.stamp_ns, dtype=np.int64)
        if offsets is not None:
            times = times + np.round(np.asarray(offsets)[keep] * _NS).astype(np.int64)
        world, ok, origin = deskew_points(
            points,
            times,
            trajectory,
            bin_ns=max(round(cfg.deskew_bin_s * _NS), 1),
            max_gap_ns=3 * period,
            extrapolate_ns=2 * period,
        )
        if not bool(ok.any()):
            continue  # a sweep the odometry skipped: no pose covers it
        intensity = cloud.fields.get("intensity")
        voxels.add(
            world[ok],
            origin,
            np.asarray(intensity, dtype=np.float64)[keep][ok] if intensity is not None else None,
        )


def _quality(
    cloud: PointCloud, trajectory: Trajectory, truth: Trajectory | None, config: MapJobConfig
) -> dict[str, Any]:
    out: dict[str, Any] = {"map": map_quality(cloud.positions, config=config.quality).to_json()}
    if truth is not None:
        try:
            relative = rpe(trajectory, truth, delta=config.rpe_delta_m, delta_unit="m")
        except InputError:  # a path shorter than the delta: per frame instead
            relative = rpe(trajectory, truth, delta=1, delta_unit="frames")
        out["trajectory"] = {
            "ate": ate(trajectory, truth, align="se3").to_json(),
            "rpe": relative.to_json(),
        }
    return out


def _duration_s(stamps_ns: NDArray[np.int64]) -> float:
    if stamps_ns.size < 2:
        return 0.0
    period = float(np.median(np.diff(stamps_ns)))
    return float(stamps_ns[-1] - stamps_ns[0] + period) / _NS


def _resolved_config(config: MapJobConfig, track: SensorTrack) -> MapJobConfig:
    update: dict[str, Any] = {"poses": track.source}
    update.update(track.resolved)
    return config.model_copy(update=update)


def _write_outputs(
    out: Path,
    trajectory: Trajectory,
    cloud: PointCloud,
    quality: dict[str, Any],
    config: MapJobConfig,
) -> None:
    with staged_output_dir(out, merge=OUTPUT_FILES) as staging:
        write_tum(staging / "trajectory.tum", trajectory)
        write_point_cloud(staging / "map.ply", cloud)
        write_json(staging / "quality.json", quality)
        save_yaml(
            staging / "config.resolved.yaml",
            config.model_dump(mode="json"),
            header="# anomap map: the configuration this map was made with, defaults filled in",
        )
