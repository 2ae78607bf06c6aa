"""``anomap sim``: simulate an inspection (or a series of them) into a recording, a rig and truth.

::

    simulate(SimConfig(scene="plenum", series=4), Path("build/plenum"))

writes, for one inspection (``series=1``)::

    DIR/config.resolved.yaml   the SimConfig with every default filled in
    DIR/recording[.bag]        the robot's recording (ROS 2 sqlite3 by default)
    DIR/rig.yaml               its rig: sensors, topics, units (calibration is in the bag)
    DIR/truth/                 what really was there (sim/truth.py, docs/simulator.md)

and for a series ``DIR/inspection_00`` (the baseline, no faults) … ``DIR/inspection_{K-1}``
(each with its faults), each with recording, rig.yaml and truth/, all of the same site (seed).

The recording is what the robot's drivers would have logged: header stamps are sensor time,
log times later (a LiDAR sweep 100 ms after its start, when it is complete; images 20 ms;
IMU 1 ms; odometry and tf 2 ms; ambient readings 5 ms). ``/tf_static`` (latched) holds
base_link → every sensor frame; ``/tf`` and ``/odom`` (50 Hz) hold ``odom → base_link``, and
the odometry is perfect: the odom frame *is* the map frame (``T_map_odom = I``), so truth and
odometry agree and a mapping stage's drift is its own. Stamps start at a fixed epoch
(:data:`START_NS`, inspection k a week later per k), never the wall clock, and every random
draw comes from ``np.random.default_rng([seed, state, stream])``: the same config gives the
same bytes.

Everything is written into ``DIR.partial-XXXX/`` beside DIR and renamed onto DIR at the end, so
an interrupted run leaves no half output; an existing DIR is replaced only with
``overwrite=True``.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator

from anomap.config.loading import load_model
from anomap.core.recording import ProgressCallback, RecordingFormat
from anomap.core.records import (
    ImageRecord,
    ImuRecord,
    ScalarRecord,
    ScanRecord,
    SensorRecord,
    TransformRecord,
    TransformsRecord,
)
from anomap.core.trajectory import Trajectory
from anomap.errors import InputError
from anomap.io.atomic import staged_output_dir
from anomap.io.recording.encode import (
    CAMERA_INFO,
    IMAGE,
    IMU,
    ODOMETRY,
    POINTCLOUD2,
    RELATIVE_HUMIDITY,
    TEMPERATURE,
    TF_MESSAGE,
)
from anomap.io.recording.writer import open_writer
from anomap.io.yamlfile import save_yaml
from anomap.sim import platforms
from anomap.sim.platforms import PLATFORM_NAMES, Platform, PlatformConfig, PlatformName
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.realism import (
    IDEAL,
    DriverProfile,
    DriverRealism,
    draw_profile,
    driver_sweep,
    log_times,
    time_layout,
)
from anomap.sim.rigs import (
    BASE_FRAME,
    ODOM_FRAME,
    ODOM_TOPIC,
    TF_LOG_DELAY_NS,
    TF_RATE_HZ,
    RigConfig,
    SimRig,
    SimSensor,
    build_sim_rig,
    check_sensor_keys,
)
from anomap.sim.scene import Scene
from anomap.sim.scenes import DEFAULT_SCENE, check_faults, get_scene, scene_spec
from anomap.sim.sensors import (
    ambient_samples,
    imu_samples,
    render_acoustic,
    render_depth,
    render_rgb,
    render_sweep,
    render_thermal,
)
from anomap.sim.truth import TruthWriter, to_jsonable

if TYPE_CHECKING:
    from anomap.io.atomic import StagedOutputDir
    from anomap.io.recording.writer import RecordingWriter

FloatArray = NDArray[np.float64]

#: First stamp of an inspection: 2023-11-14 22:13:20 UTC (as sim/sample.py).
START_NS = 1_700_000_000_000_000_000
MS = 1_000_000
S = 1_000_000_000
#: Inspections of a series are a week apart.
SERIES_INTERVAL_S = 7 * 24 * 3600.0

#: Accepted spellings of ``format`` beyond the writer's own names.
FORMAT_ALIASES: dict[str, RecordingFormat] = {
    "mcap": "ros2-mcap",
    "ros2": "ros2-sqlite3",
    "sqlite3": "ros2-sqlite3",
    "db3": "ros2-sqlite3",
    "bag": "ros1",
}

#: Random stream ids: ``default_rng([seed, state, STREAM[...]])``. Fixed numbers, so adding a
#: sensor never changes another's noise.
STREAM: dict[str, int] = {
    "platform": 1,
    "faults": 2,
    "lidar": 10,
    "rgb": 11,
    "depth": 12,
    "thermal": 13,
    "acoustic": 14,
    "imu": 15,
    "env_temperature": 16,
    "env_humidity": 17,
    "realism": 20,
    "realism_lidar": 21,
    "realism_log": 22,
}


class SimConfig(BaseModel):
    """The simulator's stage config (``anomap sim``); written resolved to
    ``DIR/config.resolved.yaml``."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    scene: str = DEFAULT_SCENE
    """A registered scene (sim/scenes/__init__.py)."""
    seed: int = Field(0, ge=0)
    """The site: the same seed is the same site, bit for bit."""
    faults: tuple[str, ...] = ()
    """Fault kinds of the scene. One inspection: all of them. A series: each later inspection
    takes the next non-empty combination of them (singles, then pairs, ...); empty: drawn from
    the scene's FAULT_KINDS by seed."""
    series: int = Field(1, ge=1, le=100)
    """Inspections of the same site; the first is the fault-free baseline when > 1."""
    format: RecordingFormat = "ros2-sqlite3"
    """Recording format (ROS 2 sqlite3, as ``ros2 bag record`` writes by default)."""
    duration_s: float | None = Field(None, gt=0)
    """Recording length; None: the scene's default run (``SceneSpec.default_duration_s``: the
    furnace's first minute), else the platform's whole route. Past the route's end the
    platform stands still."""
    scale: float = Field(1.0, gt=0, le=1)
    """Image resolution (and LiDAR azimuth samples) factor; 1 is the sensors' native one."""
    platform: PlatformName | None = None
    """None: the scene's DEFAULT_PLATFORM."""
    sensors: tuple[str, ...] | None = None
    """Sensor keys (sim/rigs.py); None: the scene's DEFAULT_SENSORS."""
    platform_params: PlatformConfig = Field(default_factory=PlatformConfig)
    rig: RigConfig = Field(default_factory=RigConfig)
    start_ns: int = Field(START_NS, ge=0)
    """First stamp of the first inspection (ns since the epoch)."""
    series_interval_s: float = Field(SERIES_INTERVAL_S, gt=0)
    realism: DriverRealism = Field(default_factory=DriverRealism)
    """How kind the drivers are (sim/realism.py): ``ideal`` (the default) or ``randomised``
    stamps, time fields, point order, losses, log jitter and IMU clock, rate and bias."""

    @field_validator("format", mode="before")
    @classmethod
    def _format_alias(cls, value: Any) -> Any:
        return FORMAT_ALIASES.get(value, value) if isinstance(value, str) else value

    @classmethod
    def from_options(
        cls,
        scene: str,
        *,
        seed: int = 0,
        faults: str | None = None,
        series: int = 1,
        format: str = "ros2-sqlite3",
        duration_s: float | None = None,
        scale: float = 1.0,
        platform: str | None = None,
        sensors: str | None = None,
    ) -> SimConfig:
        """The config of ``anomap sim``'s options (``faults`` and ``sensors`` comma-separated;
        None: the scene's). Raises InputError naming the option that is wrong."""

        def split(text: str | None) -> list[str]:
            return [part.strip() for part in (text or "").split(",") if part.strip()]

        data: dict[str, Any] = {
            "scene": scene,
            "seed": seed,
            "faults": split(faults),
            "series": series,
            "format": format,
            "duration_s": duration_s,
            "scale": scale,
        }
        if platform is not None:
            data["platform"] = platform
        if sensors is not None:
            data["sensors"] = split(sensors)
        return load_model(cls, data, source="anomap sim", error=InputError)


@dataclass(frozen=True, slots=True)
class InspectionResult:
    """One written inspection. Paths are final (after the run's rename)."""

    state: int
    folder: Path
    recording: Path
    rig: Path
    truth: Path
    faults: tuple[str, ...]
    message_counts: dict[str, int]
    recording_bytes: int
    duration_s: float


@dataclass(frozen=True, slots=True)
class SimResult:
    """What :func:`simulate` wrote."""

    out: Path
    config: SimConfig
    inspections: tuple[InspectionResult, ...]

    def lines(self) -> list[str]:
        """A short human summary (the CLI prints it)."""
        cfg = self.config
        out = [
            f"simulated {cfg.scene} (seed {cfg.seed}, {cfg.platform}, "
            f"{', '.join(cfg.sensors or ())}) into {self.out}"
        ]
        for r in self.inspections:
            faults = ", ".join(r.faults) if r.faults else "none"
            n = sum(r.message_counts.values())
            out.append(
                f"  {r.recording}: {n} messages, {r.duration_s:.1f} s, "
                f"{r.recording_bytes / 1e6:.1f} MB; faults: {faults}"
            )
            out.append(f"  {r.rig}, {r.truth}/")
        out.append(f"  {self.out / 'config.resolved.yaml'}")
        return out


# ----------------------------------------------------------------------------------------------
# resolving the config


def resolve_config(config: SimConfig) -> SimConfig:
    """``config`` with the scene's defaults filled in (platform, sensors, the registry's and
    the scene's mounting hints under the user's own settings, the registry's default duration
    when none is given); checks scene, faults, sensors."""
    spec = scene_spec(config.scene)
    module = get_scene(config.scene)
    check_faults(config.scene, config.faults)
    platform = config.platform or module.DEFAULT_PLATFORM
    if platform not in PLATFORM_NAMES:
        msg = f"scene {config.scene!r} asks for platform {platform!r}; use one of {PLATFORM_NAMES}"
        raise InputError(msg)
    sensors = check_sensor_keys(config.sensors or module.DEFAULT_SENSORS)
    # mounting hints of the baseline scene (its metadata["route"]): camera angles and heights
    hints = _scene_hints(module.build(seed=config.seed, faults=(), state=0), platform)
    platform_params = _merged(
        config.platform_params, {**spec.platform_defaults, **hints["platform"]}
    )
    rig = _merged(config.rig, {**spec.rig_defaults, **hints["rig"]})
    duration_s = config.duration_s if config.duration_s is not None else spec.default_duration_s
    return config.model_copy(
        update={
            "platform": platform,
            "sensors": sensors,
            "platform_params": platform_params,
            "rig": rig,
            "duration_s": duration_s,
        }
    )


def _merged(model: BaseModel, defaults: Mapping[str, Any]) -> Any:
    """``model`` with ``defaults`` applied to the fields the user did not set."""
    update = {k: v for k, v in defaults.items() if k not in model.model_fields_set}
    return type(model).model_validate({**model.model_dump(), **update}) if update else model


def _scene_hints(scene: Scene, platform: str) -> dict[str, dict[str, Any]]:
    """Mounting hints a scene gives in ``metadata["route"]``: ``camera_pitch_deg``,
    ``camera_yaw_deg`` or ``facade_side`` ("left"/"right"), ``camera_height_m`` (the
    handheld walk's height), ``altitude_m`` (a drone's; also ``metadata["survey"]``)."""
    route = scene.metadata.get("route") if isinstance(scene.metadata, dict) else None
    survey = scene.metadata.get("survey") if isinstance(scene.metadata, dict) else None
    rig: dict[str, Any] = {}
    plat: dict[str, Any] = {}
    if isinstance(survey, dict) and "altitude_m" in survey:
        plat["altitude_m"] = float(survey["altitude_m"])
    if isinstance(route, dict):
        if "camera_pitch_deg" in route:
            rig["camera_pitch_deg"] = float(route["camera_pitch_deg"])
        if "camera_yaw_deg" in route:
            rig["camera_yaw_deg"] = float(route["camera_yaw_deg"])
        elif route.get("facade_side") in ("left", "right"):
            rig["camera_yaw_deg"] = 90.0 if route["facade_side"] == "left" else -90.0
        if "camera_height_m" in route and platform == "handheld_walk":
            plat["walk_height_m"] = float(route["camera_height_m"])
        if "altitude_m" in route:
            plat["altitude_m"] = float(route["altitude_m"])
    return {"rig": rig, "platform": plat}


def series_faults(config: SimConfig, fault_kinds: Sequence[str]) -> list[tuple[str, ...]]:
    """The faults of each inspection: one inspection takes ``config.faults``; a series starts
    with the baseline (none) and cycles through the non-empty combinations of the fault pool
    (``config.faults``, or the scene's kinds shuffled by seed), smallest first."""
    if config.series == 1:
        return [tuple(config.faults)]
    pool = list(config.faults)
    if not pool:
        rng = np.random.default_rng([config.seed, 0, STREAM["faults"]])
        pool = [fault_kinds[i] for i in rng.permutation(len(fault_kinds))]
    combos = [c for r in range(1, len(pool) + 1) for c in itertools.combinations(pool, r)]
    if not combos:
        return [()] * config.series
    return [()] + [combos[(k - 1) % len(combos)] for k in range(1, config.series)]


# ----------------------------------------------------------------------------------------------
# planning one inspection


@dataclass(frozen=True, eq=False)
class InspectionPlan:
    """Everything one inspection's messages are made from."""

    config: SimConfig
    state: int
    faults: tuple[str, ...]
    scene: Scene
    platform: Platform
    rig: SimRig
    start_ns: int
    duration_ns: int
    profile: DriverProfile = IDEAL


def plan_inspection(config: SimConfig, state: int, faults: tuple[str, ...]) -> InspectionPlan:
    """Scene, platform trajectory and rig of inspection ``state`` (``config`` resolved)."""
    module = get_scene(config.scene)
    # 1. the site at this inspection, with its faults
    scene = module.build(seed=config.seed, faults=faults, state=state)
    # 2. where the platform goes, and the rig it carries
    waypoints = np.asarray(module.route_waypoints(scene), dtype=np.float64).reshape(-1, 3)
    platform_name = str(config.platform)
    floor_z = float(scene.bounds_m[0][2])
    mast = max(float(waypoints[:, 2].mean()) - floor_z, 0.3) if len(waypoints) else 0.3
    rig = build_sim_rig(
        config.sensors or (), platform_name, config.rig, scale=config.scale, mast_height_m=mast
    )
    profile = draw_profile(
        config.realism, np.random.default_rng([config.seed, state, STREAM["realism"]])
    )
    imu_names = {s.name for s in rig.sensors if s.spec.kind == "imu"}
    if profile.imu_rate_hz is not None and imu_names:
        rates = {**dict.fromkeys(imu_names, profile.imu_rate_hz), **config.rig.rates_hz}
        rig_cfg = config.rig.model_copy(update={"rates_hz": rates})
        rig = build_sim_rig(
            config.sensors or (), platform_name, rig_cfg, scale=config.scale, mast_height_m=mast
        )
    rng = np.random.default_rng([config.seed, state, STREAM["platform"]])
    # 3. the platform's trajectory (a real gait rolls and pitches the body)
    platform_params = config.platform_params
    if not profile.ideal and not (platform_params.gait_roll_deg or platform_params.gait_pitch_deg):
        platform_params = platform_params.model_copy(
            update={
                "gait_roll_deg": profile.platform_roll_deg,
                "gait_pitch_deg": profile.platform_pitch_deg,
            }
        )
    platform = make_platform(
        platform_name, waypoints, platform_params, rig=rig, rng=rng, floor_z=floor_z
    )
    duration_s = config.duration_s if config.duration_s is not None else platform.duration_s
    start_ns = config.start_ns + round(state * config.series_interval_s * S)
    return InspectionPlan(
        config,
        state,
        faults,
        scene,
        platform,
        rig,
        start_ns,
        max(1, round(duration_s * S)),
        profile,
    )


def make_platform(
    name: str,
    waypoints: FloatArray,
    config: PlatformConfig,
    *,
    rig: SimRig,
    rng: np.random.Generator,
    floor_z: float = 0.0,
) -> Platform:
    """The platform ``name`` on the scene's ``waypoints`` (module docstring of platforms.py).

    stop_and_capture: the waypoints are where the sensor hub goes; base_link (the AGV) stands
    on the floor below them and the mast carries the hub (rigs.py)."""
    if name == "ground_route":
        return platforms.ground_route(waypoints, config)
    if name == "handheld_walk":
        return platforms.handheld_walk(waypoints, config, rng=rng)
    if name == "drone_lawnmower":
        cam = rig.survey_camera()
        if cam is None or cam.camera is None:
            msg = "a drone survey needs a camera (rgb, thermal or depth) to plan its overlaps"
            raise InputError(msg)
        model = cam.model
        return platforms.drone_lawnmower(
            waypoints,
            config,
            footprint_fov_deg=(float(model.hfov_deg), float(model.vfov_deg)),
            frame_rate_hz=cam.spec.rate_hz,
        )
    if name == "stop_and_capture":
        base = waypoints.copy()
        base[:, 2] = floor_z
        return platforms.stop_and_capture(base, config, rng=rng)
    msg = f"unknown platform {name!r}; use one of {', '.join(PLATFORM_NAMES)}"
    raise InputError(msg)


# ----------------------------------------------------------------------------------------------
# message streams

#: (log_ns, order, topic, record): merged by log time, then by stream order.
Item = tuple[int, int, str, SensorRecord]


class TruthSink(Protocol):
    """What the streams report besides messages (sim.truth.TruthWriter)."""

    def add_stamp(self, stamp_ns: int) -> None: ...
    def add_mask(self, sensor: str, stamp_ns: int, instance_id: NDArray[Any]) -> None: ...
    def add_lidar_labels(self, sensor: str, stamp_ns: int, instance_id: NDArray[Any]) -> None: ...
    def add_acoustic_peaks(self, sensor: str, stamp_ns: int, peaks: Any) -> None: ...


def sensor_stamps(plan: InspectionPlan, sensor: SimSensor, index: int) -> NDArray[np.int64]:
    """Header stamps of a sensor: periodic from its phase; a stop-and-capture rig's cameras and
    LiDAR capture once per stop instead, one after another (STF-Inspector Sec. 2.1: "sensors operate
    sequentially"), ``index`` × 0.2 s after the capture time."""
    captures = plan.platform.capture_times_s
    if captures and sensor.spec.kind in ("lidar", "rgb", "depth", "thermal", "acoustic"):
        offsets = np.asarray(captures, dtype=np.float64) + 0.2 * index
        stamps = plan.start_ns + np.rint(offsets * S).astype(np.int64)
        return stamps[stamps < plan.start_ns + plan.duration_ns]
    return plan.start_ns + np.arange(sensor.spec.phase_ns, plan.duration_ns, sensor.period_ns)


def _t_s(plan: InspectionPlan, stamps_ns: NDArray[np.int64] | int) -> Any:
    return (np.asarray(stamps_ns, dtype=np.int64) - plan.start_ns).astype(np.float64) / S


def _pose_fn(plan: InspectionPlan, sensor: SimSensor) -> Callable[[FloatArray], FloatArray]:
    T_base_sensor = sensor.T_base_sensor

    def T_map_sensor_at(t_s: FloatArray) -> FloatArray:
        out: FloatArray = plan.platform.pose(t_s) @ T_base_sensor
        return out

    return T_map_sensor_at


def lidar_stream(
    plan: InspectionPlan,
    sensor: SimSensor,
    order: int,
    raycaster: Any,
    truth: TruthSink,
    stamps: NDArray[np.int64],
) -> Iterator[Item]:
    """One ScanRecord per sweep, logged when the sweep ends; per-point labels to the truth."""
    rng = np.random.default_rng([plan.config.seed, plan.state, STREAM["lidar"]])
    pose = _pose_fn(plan, sensor)
    sweep_ns = round(sensor.model.sweep_duration_s * S)
    profile = lidar_profile(plan.profile, sensor)
    if profile.ideal:
        for stamp in stamps.tolist():
            sweep = render_sweep(raycaster, plan.scene, sensor.model, pose, _t_s(plan, stamp), rng)
            # the truth covers the whole sweep: its start and its last firing
            truth.add_stamp(stamp)
            truth.add_stamp(stamp + sweep_ns)
            truth.add_lidar_labels(sensor.name, stamp, sweep.instance_id)
            record = ScanRecord(stamp, sensor.spec.frame_id, sweep.cloud)
            yield stamp + sensor.spec.log_delay_ns, order, sensor.spec.topic, record
        return
    # a real driver (sim/realism.py): its stamp, time field, order, losses and log times
    driver_rng = np.random.default_rng([plan.config.seed, plan.state, STREAM["realism_lidar"]])
    log_rng = np.random.default_rng([plan.config.seed, plan.state, STREAM["realism_log"], order])
    last_firing_ns = round(float(sensor.model.firing_pattern()[0].max()) * S)
    logs = log_times(
        stamps + last_firing_ns,
        sensor.spec.log_delay_ns - last_firing_ns,
        profile=profile,
        rng=log_rng,
    )
    for stamp, log_ns in zip(stamps.tolist(), logs.tolist(), strict=True):
        sweep = render_sweep(raycaster, plan.scene, sensor.model, pose, _t_s(plan, stamp), rng)
        out = driver_sweep(
            sweep.cloud,
            stamp,
            sweep_ns=last_firing_ns,
            azimuth_span_s=sensor.model.sweep_duration_s,
            profile=profile,
            rng=driver_rng,
        )
        if out is None:
            continue  # a dropped sweep
        header_ns, cloud, index = out
        truth.add_stamp(stamp)
        truth.add_stamp(stamp + sweep_ns)
        truth.add_stamp(header_ns)
        labels = np.where(index >= 0, sweep.instance_id[np.maximum(index, 0)], 0)
        truth.add_lidar_labels(sensor.name, header_ns, labels.astype(sweep.instance_id.dtype))
        record = ScanRecord(header_ns, sensor.spec.frame_id, cloud)
        yield max(log_ns, header_ns), order, sensor.spec.topic, record


#: LiDARs whose driver has one time convention whatever the realism: the Livox driver stamps a
#: frame at its start with ``offset_time`` uint32 ns.
_LIDAR_DRIVERS: dict[str, DriverProfile] = {
    "lidar_livox_mid70": DriverProfile(time_field="livox"),
}


def lidar_profile(profile: DriverProfile, sensor: SimSensor) -> DriverProfile:
    """The driver profile of a LiDAR: the inspection's, with a vendor's fixed convention."""
    fixed = _LIDAR_DRIVERS.get(sensor.spec.key)
    if fixed is None:
        return profile
    return dataclasses.replace(profile, time_field=fixed.time_field, stamp_at=fixed.stamp_at)


def camera_stream(
    plan: InspectionPlan,
    sensor: SimSensor,
    order: int,
    raycaster: Any,
    truth: TruthSink,
    stamps: NDArray[np.int64],
) -> Iterator[Item]:
    """CameraInfo + image per frame (same stamp and log time, info first, as drivers do);
    the instance mask (or the acoustic peaks) to the truth."""
    kind = sensor.spec.kind
    rng = np.random.default_rng([plan.config.seed, plan.state, STREAM[kind]])
    pose = _pose_fn(plan, sensor)
    info_topic = str(sensor.spec.camera_info_topic)
    for stamp in stamps.tolist():
        T_map_cam = pose(np.array([_t_s(plan, stamp)]))[0]
        pixels, ids, peaks = render_image(kind, raycaster, plan.scene, sensor, T_map_cam, rng)
        truth.add_stamp(stamp)
        if ids is not None:
            truth.add_mask(sensor.name, stamp, ids)
        if peaks is not None:
            truth.add_acoustic_peaks(sensor.name, stamp, peaks)
        log = stamp + sensor.spec.log_delay_ns
        yield log, order, info_topic, sensor.camera_info(stamp)
        image = ImageRecord(stamp, sensor.spec.frame_id, str(sensor.spec.encoding), pixels)
        yield log, order, sensor.spec.topic, image


def render_image(
    kind: str,
    raycaster: Any,
    scene: Scene,
    sensor: SimSensor,
    T_map_cam: FloatArray,
    rng: np.random.Generator,
) -> tuple[NDArray[Any], NDArray[Any] | None, Any]:
    """Pixels in the sensor's encoding, the instance mask (None for acoustic) and the acoustic
    peaks (None for the others) of one frame."""
    cam = sensor.camera
    if cam is None:
        msg = f"sensor {sensor.name!r} has no camera model"
        raise InputError(msg)
    if kind == "rgb":
        rgb = render_rgb(raycaster, scene, cam, T_map_cam, sensor.model, rng)
        return rgb.rgb, rgb.instance_id, None
    if kind == "depth":
        d = render_depth(raycaster, scene, cam, T_map_cam, sensor.model, rng)
        return depth_to_mm(d.depth_m), d.instance_id, None
    if kind == "thermal":
        th = render_thermal(raycaster, scene, cam, T_map_cam, sensor.model, rng)
        return th.centikelvin, th.instance_id, None
    ac = render_acoustic(raycaster, scene, cam, T_map_cam, sensor.model, rng)
    return ac.spl_db, None, [peak_record(p) for p in ac.peaks]


def depth_to_mm(depth_m: NDArray[np.float32]) -> NDArray[np.uint16]:
    """16UC1 millimetres (REP 118), 0 where there is no return (NaN) or beyond 65.535 m."""
    d = np.asarray(depth_m, dtype=np.float64)
    mm = np.where(np.isfinite(d), np.rint(d * 1000.0), 0.0)
    mm = np.where((mm > 0) & (mm <= 65535), mm, 0.0)
    return mm.astype(np.uint16)


def peak_record(peak: Any) -> dict[str, Any]:
    """An AcousticPeak as JSON-ready values."""
    out: dict[str, Any] = to_jsonable(peak)
    return out


def imu_stream(
    plan: InspectionPlan, sensor: SimSensor, order: int, stamps: NDArray[np.int64]
) -> Iterator[Item]:
    """IMU samples in chunks of 1 s; the bias random walk carries over between chunks. No
    orientation estimate (a raw MEMS IMU; REP 145 covariance −1)."""
    rng = np.random.default_rng([plan.config.seed, plan.state, STREAM["imu"]])
    pose = _pose_fn(plan, sensor)
    bias0: tuple[Any, Any] | None = None
    chunk = max(1, round(sensor.spec.rate_hz))
    profile = plan.profile
    model = sensor.model
    logs = stamps + sensor.spec.log_delay_ns
    if not profile.ideal:
        # a consumer IMU on its own clock: its stamps are ``offset`` after the true times
        f = profile.imu_noise_factor
        model = dataclasses.replace(
            model,
            gyro_noise_density=model.gyro_noise_density * f,
            accel_noise_density=model.accel_noise_density * f,
            gyro_bias_random_walk=model.gyro_bias_random_walk * f,
            accel_bias_random_walk=model.accel_bias_random_walk * f,
            gyro_bias_rad_s=profile.imu_gyro_bias_rad_s or model.gyro_bias_rad_s,
            accel_bias_m_s2=profile.imu_accel_bias_m_s2 or model.accel_bias_m_s2,
        )
        log_rng = np.random.default_rng(
            [plan.config.seed, plan.state, STREAM["realism_log"], order]
        )
        logs = log_times(stamps, sensor.spec.log_delay_ns, profile=profile, rng=log_rng)
    offset_ns = profile.imu_clock_offset_ns
    for start in range(0, stamps.size, chunk):
        part = stamps[start : start + chunk]
        samples = imu_samples(pose, _t_s(plan, part - offset_ns), model, rng, bias0=bias0)
        bias0 = (samples.gyro_bias[-1], samples.accel_bias[-1])
        for i, stamp in enumerate(part.tolist()):
            record = ImuRecord(
                stamp, sensor.spec.frame_id, samples.gyro[i].copy(), samples.accel[i].copy(), None
            )
            yield int(logs[start + i]), order, sensor.spec.topic, record


def env_stream(
    plan: InspectionPlan, sensor: SimSensor, order: int, stamps: NDArray[np.int64]
) -> Iterator[Item]:
    """Ambient temperature (°C) or relative humidity (0–1) readings of the scene's air."""
    kind = sensor.spec.kind
    rng = np.random.default_rng([plan.config.seed, plan.state, STREAM[kind]])
    quantity: Literal["temperature_c", "relative_humidity"]
    if kind == "env_temperature":
        air, quantity = plan.scene.ambient_temperature_c, "temperature_c"
    else:
        air, quantity = plan.scene.ambient_humidity, "relative_humidity"
    values = ambient_samples(air, _t_s(plan, stamps), sensor.model, rng).value
    variance = float(sensor.model.noise_sigma) ** 2
    for stamp, value in zip(stamps.tolist(), values.tolist(), strict=True):
        record = ScalarRecord(stamp, sensor.spec.frame_id, value, variance, quantity)
        yield stamp + sensor.spec.log_delay_ns, order, sensor.spec.topic, record


def odom_stream(plan: InspectionPlan, truth: TruthSink) -> Iterator[Item]:
    """/tf (TFMessage) and /odom (Odometry) of ``odom → base_link`` at 50 Hz: the truth."""
    period = round(S / TF_RATE_HZ)
    stamps = plan.start_ns + np.arange(0, plan.duration_ns, period, dtype=np.int64)
    for start in range(0, stamps.size, 500):
        part = stamps[start : start + 500]
        T = plan.platform.pose(_t_s(plan, part))
        for i, stamp in enumerate(part.tolist()):
            truth.add_stamp(stamp)
            tr = TransformRecord(stamp, ODOM_FRAME, BASE_FRAME, T[i])
            yield stamp + TF_LOG_DELAY_NS, 1, "/tf", TransformsRecord(stamp, (tr,))
            yield stamp + TF_LOG_DELAY_NS, 2, ODOM_TOPIC, tr


def inspection_messages(plan: InspectionPlan, raycaster: Any, truth: TruthSink) -> Iterator[Item]:
    """Every message of one inspection in log-time order (streams merged with heapq, one
    message made at a time: bounded memory for any duration)."""
    streams: list[Iterator[Item]] = [
        iter([(plan.start_ns, 0, "/tf_static", plan.rig.tf_static(plan.start_ns))]),
        odom_stream(plan, truth),
    ]
    capture_index = 0
    for k, sensor in enumerate(plan.rig.sensors):
        order = 3 + k
        kind = sensor.spec.kind
        is_capture = kind in ("lidar", "rgb", "depth", "thermal", "acoustic")
        stamps = sensor_stamps(plan, sensor, capture_index)
        capture_index += int(is_capture)
        if kind == "lidar":
            streams.append(lidar_stream(plan, sensor, order, raycaster, truth, stamps))
        elif is_capture:
            streams.append(camera_stream(plan, sensor, order, raycaster, truth, stamps))
        elif kind == "imu":
            streams.append(imu_stream(plan, sensor, order, stamps))
        else:
            streams.append(env_stream(plan, sensor, order, stamps))
    yield from heapq.merge(*streams, key=lambda item: (item[0], item[1]))


def expected_counts(plan: InspectionPlan) -> dict[str, int]:
    """Messages per topic of an inspection (for progress and tests)."""
    counts = {"/tf_static": 1}
    n_tf = int(np.arange(0, plan.duration_ns, round(S / TF_RATE_HZ)).size)
    counts["/tf"] = counts[ODOM_TOPIC] = n_tf
    capture_index = 0
    for sensor in plan.rig.sensors:
        kind = sensor.spec.kind
        is_capture = kind in ("lidar", "rgb", "depth", "thermal", "acoustic")
        n = int(sensor_stamps(plan, sensor, capture_index).size)
        capture_index += int(is_capture)
        counts[sensor.spec.topic] = n
        if sensor.spec.camera_info_topic:
            counts[sensor.spec.camera_info_topic] = n
    return counts


# ----------------------------------------------------------------------------------------------
# writing


def recording_name(fmt: RecordingFormat) -> str:
    """``recording.bag`` for ROS 1 (a file), ``recording`` otherwise (a folder)."""
    return "recording.bag" if fmt == "ros1" else "recording"


def write_inspection(
    plan: InspectionPlan,
    folder: Path,
    *,
    progress: Callable[[int], None] | None = None,
) -> tuple[dict[str, int], int]:
    """recording, rig.yaml and truth/ of one inspection into ``folder`` (a staging folder).

    Returns the messages written per topic and the recording's size in bytes."""
    folder.mkdir(parents=True, exist_ok=True)
    cfg = plan.config
    recording = folder / recording_name(cfg.format)
    truth = TruthWriter(folder / "truth")
    counts: dict[str, int] = {}
    try:
        # 1. the scene's static truth: objects, defects, faults, meshes
        truth.write_scene(
            plan.scene, scene_name=cfg.scene, seed=cfg.seed, state=plan.state, faults=plan.faults
        )
        # 2. the rig file
        save_yaml(
            folder / "rig.yaml",
            plan.rig.rig().to_yaml_dict(),
            header=f"# anomap simulated rig ({cfg.scene}, {plan.rig.platform}); docs/rig.md",
        )
        # 3. the recording: every message in log order, per-message truth alongside
        raycaster = SceneRaycaster(plan.scene)
        with open_writer(recording, format=cfg.format) as writer:
            add_topics(writer, plan.rig, plan.profile)
            for log_ns, _, topic, record in inspection_messages(plan, raycaster, truth):
                writer.write(topic, record, log_ns=log_ns)
                counts[topic] = counts.get(topic, 0) + 1
                if progress is not None:
                    progress(1)
        # 4. the trajectory truth at every sensor stamp
        stamps = truth.trajectory_stamps()
        T_map_base = plan.platform.pose(_t_s(plan, stamps))
        truth.finish(Trajectory(stamps, T_map_base, frame_id="map", child_frame=BASE_FRAME))
    except BaseException:
        truth.abort()
        raise
    return counts, _size(recording)


def add_topics(writer: RecordingWriter, rig: SimRig, profile: DriverProfile = IDEAL) -> None:
    """Declare the recording's topics: /tf_static (latched), /tf, /odom, then each sensor's
    (and its CameraInfo), named for folder recordings by the rig's sensor names."""
    msgtypes = {
        "lidar": POINTCLOUD2,
        "imu": IMU,
        "env_temperature": TEMPERATURE,
        "env_humidity": RELATIVE_HUMIDITY,
    }
    writer.add_topic("/tf_static", TF_MESSAGE, latched=True)
    writer.add_topic("/tf", TF_MESSAGE, sensor="tf")
    writer.add_topic(ODOM_TOPIC, ODOMETRY, sensor="odometry")
    for s in rig.sensors:
        msgtype = msgtypes.get(s.spec.kind, IMAGE)
        layout: Any = s.spec.layout
        lidar_time = lidar_profile(profile, s).time_field if s.spec.kind == "lidar" else None
        if lidar_time is not None:
            layout = time_layout(lidar_time)
        writer.add_topic(s.spec.topic, msgtype, layout=layout, sensor=s.name)
        if s.spec.camera_info_topic:
            writer.add_topic(s.spec.camera_info_topic, CAMERA_INFO, sensor=s.name)


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    return path.stat().st_size


def simulate(
    config: SimConfig,
    out: Path | str,
    *,
    progress: ProgressCallback | None = None,
    overwrite: bool = False,
) -> SimResult:
    """Simulate ``config`` into the folder ``out`` (module docstring); returns what was written.

    progress: called with (messages written, messages in total).
    Raises InputError for an unknown scene, fault or sensor, and when ``out`` exists and
    ``overwrite`` is False.
    """
    out = Path(out)
    if (out.exists() or out.is_symlink()) and not overwrite:
        msg = f"{out} exists already; pass --overwrite to replace it, or choose another --out"
        raise InputError(msg)
    # 1. the config with the scene's defaults filled in
    resolved = resolve_config(config)
    faults = series_faults(resolved, get_scene(resolved.scene).FAULT_KINDS)
    # 2. every inspection's scene, platform and rig
    plans = [plan_inspection(resolved, k, f) for k, f in enumerate(faults)]
    total = sum(sum(expected_counts(p).values()) for p in plans)
    done = [0]

    def step(n: int) -> None:
        done[0] += n
        if progress is not None:
            progress(done[0], total)

    # 3. write everything into a staging folder beside out; 4. the complete output replaces out
    #    in one rename as the block ends (an exception removes it, out as it was)
    results = []
    with _staged(out, overwrite=overwrite) as staging:
        save_yaml(
            staging / "config.resolved.yaml",
            resolved.model_dump(mode="json"),
            header="# anomap sim: the configuration that ran, every default filled in",
        )
        for plan in plans:
            name = f"inspection_{plan.state:02d}" if resolved.series > 1 else ""
            folder = staging / name if name else staging
            counts, size = write_inspection(plan, folder, progress=step)
            final = out / name if name else out
            results.append(
                InspectionResult(
                    plan.state,
                    final,
                    final / recording_name(resolved.format),
                    final / "rig.yaml",
                    final / "truth",
                    plan.faults,
                    counts,
                    size,
                    plan.duration_ns / S,
                )
            )
    return SimResult(out, resolved, tuple(results))


def _staged(out: Path, *, overwrite: bool) -> StagedOutputDir:
    """The staging folder ``out.partial-XXXX`` beside ``out``; without ``overwrite`` an ``out``
    that appeared while simulating is refused, not replaced."""

    def refuse(path: Path) -> None:
        msg = f"{path} appeared while simulating; pass --overwrite to replace it"
        raise InputError(msg)

    try:
        return staged_output_dir(
            out, prefix=f"{out.name}.partial-", check=None if overwrite else refuse
        )
    except OSError as err:
        msg = f"cannot create {out}: {err.strerror}; check the folder and its permissions"
        raise InputError(msg) from err


__all__ = [
    "FORMAT_ALIASES",
    "START_NS",
    "InspectionPlan",
    "InspectionResult",
    "SimConfig",
    "SimResult",
    "expected_counts",
    "plan_inspection",
    "resolve_config",
    "series_faults",
    "simulate",
]
