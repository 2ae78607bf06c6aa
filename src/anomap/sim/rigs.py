"""The simulated robot's sensors: models, camera intrinsics, mountings, topics, rates, encodings.

A rig is built from a list of sensor keys (a scene's ``DEFAULT_SENSORS``):

=================  ==========================  =========================================  ======
key                model (sim/sensors)         topic (driver convention)                  rate
=================  ==========================  =========================================  ======
lidar_vlp16        lidar.VLP16                 /velodyne_points (velodyne layout)         10 Hz
lidar_os1_32       lidar.OS1_32                /ouster/points (ouster layout)             10 Hz
lidar_livox_mid70  lidar.LIVOX_MID70 (rosette) /livox/lidar (offset_time uint32 ns)       10 Hz
rgb                rgb.L515_RGB, plumb_bob     /camera/color/image_raw, rgb8              5 Hz
depth_l515         depth.L515                  /camera/depth/image_rect_raw, 16UC1 mm     10 Hz
thermal_lepton     thermal.LEPTON_35           /thermal/image_raw, 16UC1 centikelvin      8.7 Hz
thermal_a70        thermal.A70                 /thermal/image_raw, 16UC1 centikelvin      5 Hz
thermal_640x512    thermal.XT2_640             /thermal/image_raw, 16UC1 centikelvin      2 Hz
acoustic           acoustic.SORAMA_L642        /acoustic/spl, 32FC1 dB                    2 Hz
imu                imu.BMI085 (OS1_IMU with    /imu/data (/ouster/imu)                    200 Hz
                   an OS1-32)                                                             (100)
env                ambient.SHT31_* / DHT11_*   /env/temperature, /env/humidity            1 Hz
=================  ==========================  =========================================  ======

Every camera publishes CameraInfo beside its images (``.../camera_info``) and every sensor frame
is in ``/tf_static`` as a child of ``base_link``, so :func:`SimRig.rig` (``DIR/rig.yaml``) needs
no calibration of its own: ``anomap info DIR/recording --rig DIR/rig.yaml`` resolves each
sensor's intrinsics from CameraInfo and its extrinsics from ``/tf_static``. Odometry
(``/odom``) is always part of the rig.

Mountings depend on the platform: forward-looking cameras on a ground robot (pitched 5° down,
as the sample rig) or a handheld rig (10° down), nadir cameras under a drone, a level sensor hub
on the telescopic mast of the stop-and-capture AGV (STF-Inspector Fig. 3; the hub is raised to the
capture height). A scene can ask for other camera angles (the facade walk looks left and up):
``camera_yaw_deg`` / ``camera_pitch_deg`` of :class:`RigConfig`. Camera optical frames are x
right, y down, z forward (REP 103).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from anomap.core.camera import PinholeCamera
from anomap.core.records import CameraInfoRecord, TransformRecord, TransformsRecord
from anomap.errors import InputError
from anomap.io.recording.encode import LayoutName
from anomap.rig.model import Rig, Sensor
from anomap.sim import sensors
from anomap.sim.sensors.lidar import LIVOX_MID70, LidarModel

FloatArray = NDArray[np.float64]

SensorKey = Literal[
    "lidar_vlp16",
    "lidar_os1_32",
    "lidar_livox_mid70",
    "rgb",
    "depth_l515",
    "thermal_lepton",
    "thermal_a70",
    "thermal_640x512",
    "acoustic",
    "imu",
    "env",
]
SENSOR_KEYS: tuple[str, ...] = get_args(SensorKey)

MS = 1_000_000
S = 1_000_000_000


class RigConfig(BaseModel):
    """How the simulated sensors are mounted and how often they publish."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    camera_pitch_deg: float | None = None
    """Camera elevation, degrees, positive up; None: the platform's (ground −5, handheld −10,
    drone −90 = nadir, stop-and-capture 0 = the plenum hub is level, STF-Inspector Sec. 2.1)."""
    camera_yaw_deg: float = Field(0.0, ge=-180, le=180)
    """Camera azimuth from base_link's x axis, degrees, positive left (90: looking left)."""
    lidar_pitch_deg: float = Field(0.0, ge=-90, le=90)
    """Tilt of the LiDAR's spin axis toward base_link +x, degrees: 0 level; 90 spins in the
    vertical plane across the track (Charron et al. Sec. 4.2: the UGV's VLP-16 "mounted upwards"
    to capture the undersides of infrastructure)."""
    mast_height_m: float | None = Field(None, ge=0)
    """stop_and_capture: height of the sensor hub above base_link (on the floor); None: the
    capture points' height (the telescopic link reaches 2.0–3.75 m, STF-Inspector Table 2)."""
    rgb_distortion: tuple[float, float, float, float, float] = (-0.04, 0.012, 4e-4, -3e-4, 0.0)
    """plumb_bob (k1, k2, p1, p2, k3) of the RGB camera: mild barrel distortion, typical of a
    factory-calibrated RealSense colour camera (|k1| ≲ 0.05)."""
    rates_hz: dict[str, float] = Field(default_factory=dict)
    """Per rig sensor name (``lidar``, ``rgb``, ``thermal``, ...): overrides the table's rate."""
    env_model: Literal["sht31", "dht11"] = "sht31"
    """Ambient sensor: Sensirion SHT31, or the DHT11 of STF-Inspector's sensor hub (Table 1)."""


@dataclass(frozen=True, slots=True)
class SensorSpec:
    """One row of the sensor table (module docstring).

    name: the rig's sensor name; phase_ns: first stamp after the recording starts (sensors are
    not synchronised on a real robot); log_delay_ns: log time minus header stamp (a LiDAR
    sweep is published when it ends, images after readout and transfer).
    """

    key: str
    name: str
    kind: str
    topic: str
    frame_id: str
    rate_hz: float
    phase_ns: int
    log_delay_ns: int
    camera_info_topic: str | None = None
    encoding: str | None = None
    units: str | None = None
    layout: LayoutName = "generic"


SENSOR_TABLE: dict[str, SensorSpec] = {
    "lidar_vlp16": SensorSpec(
        "lidar_vlp16",
        "lidar",
        "lidar",
        "/velodyne_points",
        "velodyne",
        10.0,
        0,
        100 * MS,
        layout="velodyne",
    ),
    "lidar_livox_mid70": SensorSpec(
        "lidar_livox_mid70",
        "lidar",
        "lidar",
        "/livox/lidar",
        "livox_frame",
        10.0,
        0,
        100 * MS,
    ),
    "lidar_os1_32": SensorSpec(
        "lidar_os1_32",
        "lidar",
        "lidar",
        "/ouster/points",
        "os_lidar",
        10.0,
        0,
        100 * MS,
        layout="ouster",
    ),
    "rgb": SensorSpec(
        "rgb",
        "rgb",
        "rgb",
        "/camera/color/image_raw",
        "camera_color_optical_frame",
        5.0,
        13 * MS,
        20 * MS,
        "/camera/color/camera_info",
        "rgb8",
    ),
    "depth_l515": SensorSpec(
        "depth_l515",
        "depth",
        "depth",
        "/camera/depth/image_rect_raw",
        "camera_depth_optical_frame",
        10.0,
        29 * MS,
        20 * MS,
        "/camera/depth/camera_info",
        "16UC1",
        "mm",
    ),
    "thermal_lepton": SensorSpec(
        "thermal_lepton",
        "thermal",
        "thermal",
        "/thermal/image_raw",
        "thermal_optical_frame",
        8.7,
        40 * MS,
        20 * MS,
        "/thermal/camera_info",
        "16UC1",
        "centikelvin",
    ),
    "thermal_a70": SensorSpec(
        "thermal_a70",
        "thermal",
        "thermal",
        "/thermal/image_raw",
        "thermal_optical_frame",
        5.0,
        40 * MS,
        20 * MS,
        "/thermal/camera_info",
        "16UC1",
        "centikelvin",
    ),
    "thermal_640x512": SensorSpec(
        "thermal_640x512",
        "thermal",
        "thermal",
        "/thermal/image_raw",
        "thermal_optical_frame",
        2.0,
        40 * MS,
        20 * MS,
        "/thermal/camera_info",
        "16UC1",
        "centikelvin",
    ),
    "acoustic": SensorSpec(
        "acoustic",
        "acoustic",
        "acoustic",
        "/acoustic/spl",
        "acoustic_optical_frame",
        2.0,
        290 * MS,
        20 * MS,
        "/acoustic/camera_info",
        "32FC1",
        "db",
    ),
    "imu": SensorSpec("imu", "imu", "imu", "/imu/data", "imu_link", 200.0, 3 * MS, 1 * MS),
    "env_temperature": SensorSpec(
        "env",
        "env_temperature",
        "env_temperature",
        "/env/temperature",
        "env_link",
        1.0,
        500 * MS,
        5 * MS,
    ),
    "env_humidity": SensorSpec(
        "env",
        "env_humidity",
        "env_humidity",
        "/env/humidity",
        "env_link",
        1.0,
        520 * MS,
        5 * MS,
    ),
}

#: The Ouster's own IMU replaces the separate one when the rig has an OS1 (its driver's topic).
_OS1_IMU_SPEC = SensorSpec("imu", "imu", "imu", "/ouster/imu", "os_imu", 100.0, 3 * MS, 1 * MS)

#: Odometry and tf: 50 Hz, logged 2 ms after the stamp (as sim/sample.py).
ODOM_TOPIC = "/odom"
TF_RATE_HZ = 50.0
TF_LOG_DELAY_NS = 2 * MS
BASE_FRAME = "base_link"
ODOM_FRAME = "odom"

#: Optical frame (x right, y down, z forward) in base_link (x forward, y left, z up).
R_BASE_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

#: Default camera elevation per platform, degrees (positive up).
PLATFORM_CAMERA_PITCH_DEG: dict[str, float] = {
    "ground_route": -5.0,
    "handheld_walk": -10.0,
    "drone_lawnmower": -90.0,
    "stop_and_capture": 0.0,
}

#: Lateral offsets of the cameras on their bracket (m, +y left), as on a real sensor head:
#: the L515's colour and depth cameras 2 cm apart, thermal and acoustic either side.
_CAMERA_Y_M = {"rgb": 0.0, "depth": -0.02, "thermal": 0.06, "acoustic": -0.08}

#: The OS1's IMU inside its housing: ``imu_to_sensor_transform`` of the Ouster metadata (mm).
_OS1_IMU_OFFSET_M = (0.006253, -0.011775, 0.007645)

#: ``scale`` never shrinks an image below this width (or its native one, if smaller).
_MIN_SCALED_WIDTH_PX = 64


@dataclass(frozen=True, eq=False)
class SimSensor:
    """One simulated sensor: its table row, model, camera and mounting.

    model: the sim/sensors preset (scaled for ``scale`` < 1); camera: the PinholeCamera its
    CameraInfo carries (None for non-cameras); T_base_sensor: (4, 4) from /tf_static;
    period_ns: 1 / rate.
    """

    spec: SensorSpec
    model: Any
    camera: PinholeCamera | None
    T_base_sensor: FloatArray
    period_ns: int

    @property
    def name(self) -> str:
        return self.spec.name

    def camera_info(self, stamp_ns: int) -> CameraInfoRecord:
        """The CameraInfo the driver publishes with each image."""
        cam = self.camera
        if cam is None:
            msg = f"sensor {self.name!r} is not a camera"
            raise InputError(msg)
        K = cam.K
        P = np.hstack([K, np.zeros((3, 1))])
        D = np.asarray(cam.D if cam.distortion_model != "none" else (0.0,) * 5)
        model = (
            "plumb_bob" if cam.distortion_model in ("none", "plumb_bob") else cam.distortion_model
        )
        return CameraInfoRecord(
            int(stamp_ns), self.spec.frame_id, cam.width, cam.height, model, D, K, np.eye(3), P
        )


@dataclass(frozen=True, eq=False)
class SimRig:
    """The simulated rig: every sensor, mounted on ``base_link``."""

    sensors: tuple[SimSensor, ...]
    platform: str
    base_frame: str = BASE_FRAME

    def sensor(self, name: str) -> SimSensor:
        for s in self.sensors:
            if s.name == name:
                return s
        msg = f"the rig has no sensor {name!r}; it has {', '.join(s.name for s in self.sensors)}"
        raise InputError(msg)

    def rig(self) -> Rig:
        """The rig file's model (``DIR/rig.yaml``): topics, kinds, units, CameraInfo topics;
        calibration comes from the recording."""
        sensors: dict[str, Sensor] = {}
        for s in self.sensors:
            sensors[s.name] = Sensor(
                kind=s.spec.kind,
                topic=s.spec.topic,
                camera_info_topic=s.spec.camera_info_topic,
                units=s.spec.units,
            )
        sensors["odometry"] = Sensor(kind="odometry", topic=ODOM_TOPIC)
        return Rig(base_frame=self.base_frame, sensors=sensors)

    def frames(self) -> dict[str, FloatArray]:
        """``T_base_<frame>`` of every sensor frame (each once)."""
        out: dict[str, FloatArray] = {}
        for s in self.sensors:
            out.setdefault(s.spec.frame_id, s.T_base_sensor)
        return out

    def tf_static(self, stamp_ns: int) -> TransformsRecord:
        """The latched /tf_static message: base_link -> every sensor frame."""
        return TransformsRecord(
            int(stamp_ns),
            tuple(
                TransformRecord(int(stamp_ns), self.base_frame, frame, T.copy(), static=True)
                for frame, T in self.frames().items()
            ),
        )

    def survey_camera(self) -> SimSensor | None:
        """The camera whose footprint sets a survey's overlaps: rgb, else thermal, else depth."""
        for kind in ("rgb", "thermal", "depth"):
            for s in self.sensors:
                if s.spec.kind == kind:
                    return s
        return None


# ----------------------------------------------------------------------------------------------
# kernels


def camera_rotation(pitch_deg: float, yaw_deg: float = 0.0) -> FloatArray:
    """``R_base_optical`` (3, 3) of a camera looking ``yaw_deg`` left of base_link's x axis and
    ``pitch_deg`` up; image x stays horizontal (no roll). pitch −90 is nadir (image top
    toward base_link +x)."""
    p, y = math.radians(pitch_deg), math.radians(yaw_deg)
    # rotate the forward-looking optical frame: first pitch about base y (down is +), then yaw
    Ry = np.array(
        [[math.cos(-p), 0.0, math.sin(-p)], [0.0, 1.0, 0.0], [-math.sin(-p), 0.0, math.cos(-p)]]
    )
    Rz = np.array(
        [[math.cos(y), -math.sin(y), 0.0], [math.sin(y), math.cos(y), 0.0], [0.0, 0.0, 1.0]]
    )
    out: FloatArray = Rz @ Ry @ R_BASE_OPTICAL
    return out


def _T(R: FloatArray, t: Sequence[float] | FloatArray) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def mounting(
    kind: str,
    platform: str,
    *,
    pitch_deg: float,
    yaw_deg: float,
    mast_height_m: float,
    lidar_pitch_deg: float = 0.0,
) -> FloatArray:
    """``T_base_sensor`` (4, 4) of a sensor of ``kind`` on ``platform`` (module docstring).

    Cameras sit on a bracket ahead of the body, rotated together about the bracket; the LiDAR
    on top, level; the IMU near the body's centre; the ambient sensor away from warm parts.
    """
    if platform == "ground_route":
        head, lidar, imu, env = (
            (0.30, 0.0, 0.15),
            (0.05, 0.0, 0.25),
            (0.0, 0.0, 0.05),
            (-0.10, 0.0, 0.20),
        )
    elif platform == "handheld_walk":
        head, lidar, imu, env = (
            (0.08, 0.0, 0.0),
            (0.0, 0.0, 0.15),
            (0.0, 0.0, 0.02),
            (-0.05, 0.0, 0.05),
        )
    elif platform == "drone_lawnmower":
        head, lidar, imu, env = (
            (0.05, 0.0, -0.08),
            (0.0, 0.0, 0.10),
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.05),
        )
    elif platform == "stop_and_capture":
        h = mast_height_m
        head, lidar, imu, env = (
            (0.05, 0.0, h),
            (0.0, 0.0, h + 0.10),
            (0.0, 0.0, 0.10),
            (-0.04, 0.0, h + 0.06),
        )
    else:
        msg = f"unknown platform {platform!r}"
        raise InputError(msg)
    if kind in _CAMERA_Y_M:
        R = camera_rotation(pitch_deg, yaw_deg)
        # the bracket turns with the cameras: their lateral offsets turn by the yaw
        y = math.radians(yaw_deg)
        offset = _CAMERA_Y_M[kind] * np.array([-math.sin(y), math.cos(y), 0.0])
        return _T(R, np.asarray(head) + offset)
    if kind == "lidar":
        a = math.radians(lidar_pitch_deg)
        tilt = np.array(
            [[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0], [-math.sin(a), 0.0, math.cos(a)]]
        )
        return _T(tilt, lidar)
    if kind == "imu":
        return _T(np.eye(3), imu)
    return _T(np.eye(3), env)


def scale_model(model: Any, scale: float) -> Any:
    """A LiDAR preset with ``scale`` times the azimuth samples per sweep (same sweep time), for
    fast tests; other models are unchanged (their resolution is the camera's)."""
    if scale == 1.0 or not isinstance(model, LidarModel):
        return model
    blocks = max(16, round(model.blocks_per_sweep * scale))
    sweep_s = model.sweep_duration_s
    return dataclasses.replace(model, blocks_per_sweep=blocks, block_period_s=sweep_s / blocks)


def _model_for(key: str, kind: str, config: RigConfig, with_os1: bool) -> Any:
    if key == "env":
        if config.env_model == "dht11":
            return (
                sensors.DHT11_TEMPERATURE if kind == "env_temperature" else sensors.DHT11_HUMIDITY
            )
        return sensors.SHT31_TEMPERATURE if kind == "env_temperature" else sensors.SHT31_HUMIDITY
    if key == "imu":
        return sensors.OS1_IMU if with_os1 else sensors.BMI085
    return {
        "lidar_vlp16": sensors.VLP16,
        "lidar_os1_32": sensors.OS1_32,
        "lidar_livox_mid70": LIVOX_MID70,
        "rgb": sensors.L515_RGB,
        "depth_l515": sensors.L515,
        "thermal_lepton": sensors.LEPTON_35,
        "thermal_a70": sensors.A70,
        "thermal_640x512": sensors.XT2_640,
        "acoustic": sensors.SORAMA_L642,
    }[key]


def check_sensor_keys(keys: Sequence[str]) -> tuple[str, ...]:
    """The keys as a tuple; InputError naming the valid keys for an unknown or repeated one, or
    for two sensors that would share a rig name (two LiDARs, two thermal cameras)."""
    seen: dict[str, str] = {}
    for key in keys:
        if key not in SENSOR_KEYS:
            import difflib

            close = difflib.get_close_matches(key, SENSOR_KEYS, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            msg = f"unknown sensor {key!r}{hint}; the sensors are: {', '.join(SENSOR_KEYS)}"
            raise InputError(msg)
        name = "env" if key == "env" else SENSOR_TABLE[key].name
        if name in seen:
            msg = (
                f"sensors {seen[name]!r} and {key!r} are both a {name}; a simulated rig has one "
                "sensor of each kind"
            )
            raise InputError(msg)
        seen[name] = key
    if not keys:
        msg = f"the rig needs at least one sensor; choose from {', '.join(SENSOR_KEYS)}"
        raise InputError(msg)
    return tuple(keys)


def build_sim_rig(
    keys: Sequence[str],
    platform: str,
    config: RigConfig | None = None,
    *,
    scale: float = 1.0,
    mast_height_m: float = 0.0,
) -> SimRig:
    """The rig of sensors ``keys`` on ``platform``.

    scale: image resolution factor (and LiDAR azimuth samples) for fast runs; 1 = the
        presets' native resolution.
    mast_height_m: stop_and_capture hub height when ``config.mast_height_m`` is None.
    """
    cfg = config or RigConfig()
    keys = check_sensor_keys(keys)
    if not 0.0 < scale <= 1.0:
        msg = f"scale must be in (0, 1] (1: native resolution), got {scale}"
        raise InputError(msg)
    pitch = cfg.camera_pitch_deg
    if pitch is None:
        pitch = PLATFORM_CAMERA_PITCH_DEG[platform]
    mast = cfg.mast_height_m if cfg.mast_height_m is not None else mast_height_m
    with_os1 = "lidar_os1_32" in keys
    specs: list[SensorSpec] = []
    for key in keys:
        if key == "env":
            specs += [SENSOR_TABLE["env_temperature"], SENSOR_TABLE["env_humidity"]]
        elif key == "imu" and with_os1:
            specs.append(_OS1_IMU_SPEC)
        else:
            specs.append(SENSOR_TABLE[key])
    unknown = set(cfg.rates_hz) - {s.name for s in specs} - ({"env"} if "env" in keys else set())
    if unknown:
        msg = (
            f"rates_hz names {', '.join(sorted(unknown))}, not sensors of this rig; its sensors "
            f"are {', '.join(s.name for s in specs)}"
        )
        raise InputError(msg)
    sensors: list[SimSensor] = []
    for spec in specs:
        model = scale_model(_model_for(spec.key, spec.kind, cfg, with_os1), scale)
        rate = float(cfg.rates_hz.get(spec.name, cfg.rates_hz.get(spec.key, _rate(spec, model))))
        if not math.isfinite(rate) or rate <= 0:
            msg = f"rate of sensor {spec.name!r} must be > 0 Hz, got {rate}"
            raise InputError(msg)
        camera = _camera(spec, model, cfg, scale)
        T = mounting(
            spec.kind,
            platform,
            pitch_deg=pitch,
            yaw_deg=cfg.camera_yaw_deg,
            mast_height_m=mast,
            lidar_pitch_deg=cfg.lidar_pitch_deg,
        )
        if spec is _OS1_IMU_SPEC:
            # the Ouster's IMU sits inside the LiDAR's housing
            T = mounting("lidar", platform, pitch_deg=0.0, yaw_deg=0.0, mast_height_m=mast)
            T[:3, 3] += _OS1_IMU_OFFSET_M
        spec = dataclasses.replace(spec, rate_hz=rate)
        sensors.append(SimSensor(spec, model, camera, T, round(S / rate)))
    return SimRig(tuple(sensors), platform)


def _rate(spec: SensorSpec, model: Any) -> float:
    """The table's rate; the IMU and LiDAR run at their model's rate."""
    if spec.kind == "imu":
        return float(model.rate_hz)
    if spec.kind == "lidar":
        return float(model.rotation_hz)
    return spec.rate_hz


def _camera(spec: SensorSpec, model: Any, cfg: RigConfig, scale: float) -> PinholeCamera | None:
    """The camera of an image sensor: the preset's FOV and resolution (TA-Mapping Eq. 4), scaled;
    the RGB camera gets the mild plumb_bob distortion of :class:`RigConfig`."""
    if spec.kind not in ("rgb", "depth", "thermal", "acoustic"):
        return None
    cam = PinholeCamera.from_fov(
        model.width, model.height, hfov_deg=model.hfov_deg, vfov_deg=model.vfov_deg
    )
    if spec.kind == "rgb":
        cam = dataclasses.replace(cam, distortion_model="plumb_bob", D=tuple(cfg.rgb_distortion))
    # small sensors (an acoustic array, a Lepton) keep at least 64 px across
    factor = max(scale, min(1.0, _MIN_SCALED_WIDTH_PX / cam.width))
    return cam.scaled(factor) if factor != 1.0 else cam


def rig_yaml_dict(rig: SimRig) -> dict[str, Any]:
    """What ``DIR/rig.yaml`` holds."""
    return rig.rig().to_yaml_dict()


def describe(rig: SimRig) -> list[Mapping[str, Any]]:
    """One line of facts per sensor (name, key, topic, rate, resolution) for reports."""
    out: list[Mapping[str, Any]] = []
    for s in rig.sensors:
        row: dict[str, Any] = {
            "name": s.name,
            "key": s.spec.key,
            "kind": s.spec.kind,
            "topic": s.spec.topic,
            "frame_id": s.spec.frame_id,
            "rate_hz": s.spec.rate_hz,
            "model": getattr(s.model, "name", type(s.model).__name__),
        }
        if s.camera is not None:
            row["resolution"] = [s.camera.width, s.camera.height]
        sensors_translation = s.T_base_sensor[:3, 3].tolist()
        row["translation_m"] = sensors_translation
        out.append(row)
    return out
