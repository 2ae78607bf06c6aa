"""A small, realistic sample recording: a quadruped inspection rig walking in a box-shaped room.

The rig is the one of TA-Mapping (Sec. 3.1) with a VLP-16 for the
LiDAR: a FLIR A70 thermal camera (51 x 39 deg) and a Sorama acoustic camera (90 x 51 deg), an
IMU, ambient temperature and humidity, and legged odometry. Images are smaller than the real
cameras' (thermal 160 x 120 instead of 640 x 480, acoustic 64 x 48) to keep files small.

The scene is analytic (numpy only; the full simulator comes later): a 10 x 7 x 3 m room, floor
at z = 0, with a hot spot and an air leak (sound source) on the +x wall and a warm pipe along
the +y wall, whose positions depend on the seed (:func:`sample_faults`). The robot
walks an ellipse at about 0.25 m/s with a small gait bob; odometry is ground truth
(:func:`sample_T_odom_base`).

Timing is that of real drivers: header stamps are sensor time, log times later (LiDAR: the
sweep's stamp is its start and it is logged when the sweep ends, 100 ms later; images 20 ms,
IMU 1 ms, odometry and tf 2 ms, ambient sensors 5 ms after their stamps). The generator streams,
writing each message as it is made, so ``duration_s=3000`` makes a multi-GB bag in bounded
memory. The same seed gives the same bytes.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.core.pointcloud import PointCloud
from anomap.core.recording import RecordingFormat
from anomap.core.records import (
    CameraInfoRecord,
    ImageRecord,
    ImuRecord,
    ScalarRecord,
    ScanRecord,
    SensorRecord,
    TransformRecord,
    TransformsRecord,
)
from anomap.core.transforms import R_to_quat_xyzw
from anomap.errors import InputError
from anomap.io.recording.encode import (
    CAMERA_INFO,
    IMAGE,
    IMU,
    ODOMETRY,
    POINTCLOUD2,
    RELATIVE_HUMIDITY,
    TEMPERATURE,
    TF_MESSAGE,
    LayoutName,
)
from anomap.io.recording.writer import open_writer

#: The rig of the sample recording, in the rig-file schema (``config.rig.Rig``).
SAMPLE_RIG: dict[str, Any] = {
    "base_frame": "base_link",
    "sensors": {
        "lidar": {"kind": "lidar", "topic": "/velodyne_points"},
        "thermal": {
            "kind": "thermal",
            "topic": "/thermal/image_raw",
            "camera_info_topic": "/thermal/camera_info",
            "units": "centikelvin",
        },
        "acoustic": {
            "kind": "acoustic",
            "topic": "/acoustic/spl",
            "camera_info_topic": "/acoustic/camera_info",
            "units": "db",
        },
        "imu": {"kind": "imu", "topic": "/imu/data"},
        "env_temperature": {"kind": "env_temperature", "topic": "/env/temperature"},
        "env_humidity": {"kind": "env_humidity", "topic": "/env/humidity"},
        "odometry": {"kind": "odometry", "topic": "/odom"},
    },
}

#: First stamp of the recording: 2023-11-14 22:13:20 UTC.
START_NS = 1_700_000_000_000_000_000

MS = 1_000_000
S = 1_000_000_000

#: The room: x, y, z bounds in the odom frame (m).
ROOM_MIN_M = np.array([-5.0, -3.5, 0.0])
ROOM_MAX_M = np.array([5.0, 3.5, 3.0])

# Robot path: an ellipse around the room's centre, walked counter-clockwise.
_PATH_A_M, _PATH_B_M = 3.0, 1.8
_PATH_RAD_S = 0.1
_BASE_HEIGHT_M = 0.45
_GRAVITY_M_S2 = 9.80665

# VLP-16: laser elevations in firing order (ring = rank of elevation), firing timing from the
# VLP-16 manual: 2.304 us between lasers, a 55.296 us cycle of 16 firings.
_VLP16_ELEVATION_DEG = np.array(
    [-15, 1, -13, 3, -11, 5, -9, 7, -7, 9, -5, 11, -3, 13, -1, 15], dtype=np.float64
)
_VLP16_LASER_S = 2.304e-6
_VLP16_CYCLE_S = 55.296e-6
_LIDAR_PERIOD_NS = 100 * MS
_LIDAR_FIRINGS = int(0.1 / _VLP16_CYCLE_S)  # 1808 firings per 10 Hz sweep
_FACE_REFLECTIVITY = np.array([70.0, 70.0, 55.0, 55.0, 25.0, 40.0])  # -x +x -y +y floor ceiling

THERMAL_SIZE = (160, 120)
THERMAL_FOV_DEG = (51.0, 39.0)
ACOUSTIC_SIZE = (64, 48)
ACOUSTIC_FOV_DEG = (90.0, 51.0)

#: Topic -> (period ns, phase ns after START_NS, log delay ns). The phases keep the sensors
#: unsynchronised, as on a real robot.
SCHEDULE: dict[str, tuple[int, int, int]] = {
    "/velodyne_points": (_LIDAR_PERIOD_NS, 0, _LIDAR_PERIOD_NS),
    "/imu/data": (10 * MS, 3 * MS, 1 * MS),
    "/thermal/image_raw": (500 * MS, 40 * MS, 20 * MS),
    "/thermal/camera_info": (500 * MS, 40 * MS, 20 * MS),
    "/acoustic/spl": (500 * MS, 290 * MS, 20 * MS),
    "/acoustic/camera_info": (500 * MS, 290 * MS, 20 * MS),
    "/env/temperature": (1000 * MS, 500 * MS, 5 * MS),
    "/env/humidity": (1000 * MS, 520 * MS, 5 * MS),
    "/tf": (20 * MS, 0, 2 * MS),
    "/odom": (20 * MS, 0, 2 * MS),
}

FloatArray = NDArray[np.float64]


# --------------------------------------------------------------------------------------------
# rig geometry


def _T(R: FloatArray, t: tuple[float, float, float]) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def _Ry(angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


# Optical frame (x right, y down, z forward) in base_link (x forward, y left, z up).
_R_BASE_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
_CAMERA_TILT_RAD = math.radians(5.0)  # both cameras look 5 deg down

#: Static extrinsics ``T_base_<frame>``, as /tf_static carries them.
EXTRINSICS: dict[str, FloatArray] = {
    "velodyne": _T(np.eye(3), (0.05, 0.0, 0.25)),
    "imu_link": _T(np.eye(3), (0.0, 0.0, 0.05)),
    "thermal_optical_frame": _T(_Ry(_CAMERA_TILT_RAD) @ _R_BASE_OPTICAL, (0.30, 0.06, 0.15)),
    "acoustic_optical_frame": _T(_Ry(_CAMERA_TILT_RAD) @ _R_BASE_OPTICAL, (0.30, -0.06, 0.15)),
}


def _camera_info(
    size: tuple[int, int], fov_deg: tuple[float, float], frame_id: str, stamp_ns: int
) -> CameraInfoRecord:
    # TA-Mapping, Eq. 4: f = size / (2 tan(FOV / 2)), principal point at the image centre.
    width, height = size
    fx = width / (2.0 * math.tan(math.radians(fov_deg[0]) / 2.0))
    fy = height / (2.0 * math.tan(math.radians(fov_deg[1]) / 2.0))
    K = np.array([[fx, 0.0, width / 2.0], [0.0, fy, height / 2.0], [0.0, 0.0, 1.0]])
    P = np.hstack([K, np.zeros((3, 1))])
    return CameraInfoRecord(
        stamp_ns, frame_id, width, height, "plumb_bob", np.zeros(5), K, np.eye(3), P
    )


@dataclass(frozen=True, slots=True)
class SampleFaults:
    """Where the seed put the faults, in the odom frame (m).

    The hot spot and the leak are on the +x wall, which the robot faces during its first
    seconds; the pipe is on the +y wall, seen later in the loop.
    """

    hot_spot_m: FloatArray  # (3,), 25 K above the wall around it
    pipe_z_m: float  # height of the warm pipe along the +y wall, 6 K above the wall
    leak_m: FloatArray  # (3,), the sound source (72 dB at 1 m)


def sample_faults(seed: int = 0) -> SampleFaults:
    """The fault positions the sample recording of ``seed`` shows."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    hot = np.array([ROOM_MAX_M[0], rng.uniform(-2.2, -1.4), rng.uniform(0.6, 1.2)])
    pipe_z = float(rng.uniform(2.0, 2.5))
    leak = np.array([ROOM_MAX_M[0], rng.uniform(0.5, 1.5), rng.uniform(0.5, 1.5)])
    return SampleFaults(hot, pipe_z, leak)


# --------------------------------------------------------------------------------------------
# robot motion


def _base_state(t_s: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Rotations (N, 3, 3) and positions (N, 3) of base_link in odom at times ``t_s`` (N,)
    seconds after START_NS."""
    t = np.asarray(t_s, dtype=np.float64).reshape(-1)
    phi = _PATH_RAD_S * t - math.pi / 2.0
    x = _PATH_A_M * np.cos(phi)
    y = _PATH_B_M * np.sin(phi)
    yaw = np.arctan2(_PATH_B_M * np.cos(phi), -_PATH_A_M * np.sin(phi))
    # A trot: the body bobs twice per gait cycle and rocks a little.
    z = _BASE_HEIGHT_M + 0.01 * np.sin(2.0 * math.pi * 1.6 * t)
    roll = 0.012 * np.sin(2.0 * math.pi * 0.8 * t)
    pitch = 0.008 * np.sin(2.0 * math.pi * 1.6 * t + 0.5)
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    R = np.empty((t.size, 3, 3))
    # R = Rz(yaw) @ Ry(pitch) @ Rx(roll)
    R[:, 0, 0] = cy * cp
    R[:, 0, 1] = cy * sp * sr - sy * cr
    R[:, 0, 2] = cy * sp * cr + sy * sr
    R[:, 1, 0] = sy * cp
    R[:, 1, 1] = sy * sp * sr + cy * cr
    R[:, 1, 2] = sy * sp * cr - cy * sr
    R[:, 2, 0] = -sp
    R[:, 2, 1] = cp * sr
    R[:, 2, 2] = cp * cr
    return R, np.stack([x, y, z], axis=1)


def sample_T_odom_base(t_s: FloatArray) -> FloatArray:
    """Ground-truth poses ``T_odom_base`` (N, 4, 4) at ``t_s`` (N,) seconds after START_NS."""
    R, p = _base_state(t_s)
    T = np.tile(np.eye(4), (R.shape[0], 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    return T


def _sensor_state(t_s: FloatArray, frame: str) -> tuple[FloatArray, FloatArray]:
    R_ob, p_ob = _base_state(t_s)
    T_bs = EXTRINSICS[frame]
    return R_ob @ T_bs[:3, :3], p_ob + R_ob @ T_bs[:3, 3]


# --------------------------------------------------------------------------------------------
# sensors


def _ray_box(origins: FloatArray, dirs: FloatArray) -> tuple[FloatArray, NDArray[np.intp]]:
    """Distance from ``origins`` (N, 3), inside the room, along unit ``dirs`` (N, 3) to the
    wall hit, and which face (0..5: -x, +x, -y, +y, floor, ceiling)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_hi = (ROOM_MAX_M - origins) / dirs
        t_lo = (ROOM_MIN_M - origins) / dirs
    t_axis = np.where(dirs > 0, t_hi, np.where(dirs < 0, t_lo, np.inf))
    axis = np.argmin(t_axis, axis=1)
    rng = np.take_along_axis(t_axis, axis[:, None], axis=1)[:, 0]
    sign = np.take_along_axis(dirs, axis[:, None], axis=1)[:, 0] > 0
    return rng, 2 * axis + sign.astype(np.intp)


def _lidar_scan(t0_s: float, stamp_ns: int, rng: np.random.Generator) -> ScanRecord:
    # Every point is measured from where the sensor was when its laser fired, so the sweep
    # carries the motion distortion a real one has.
    firing = np.arange(_LIDAR_FIRINGS)
    laser = np.arange(16)
    time_s = (firing[:, None] * _VLP16_CYCLE_S + laser[None, :] * _VLP16_LASER_S).reshape(-1)
    azimuth = -2.0 * math.pi * (firing * _VLP16_CYCLE_S) / 0.1  # clockwise from above
    elevation = np.radians(_VLP16_ELEVATION_DEG)
    ce = np.cos(elevation)
    dirs_s = np.stack(
        [
            (np.cos(azimuth)[:, None] * ce[None, :]).reshape(-1),
            (np.sin(azimuth)[:, None] * ce[None, :]).reshape(-1),
            np.broadcast_to(np.sin(elevation), (_LIDAR_FIRINGS, 16)).reshape(-1),
        ],
        axis=1,
    )
    firing_s = np.asarray(t0_s + firing * _VLP16_CYCLE_S, dtype=np.float64)
    R_os, p_os = _sensor_state(firing_s, "velodyne")
    R_pt = np.repeat(R_os, 16, axis=0)
    dirs_o = np.einsum("nij,nj->ni", R_pt, dirs_s)
    ranges, face = _ray_box(np.repeat(p_os, 16, axis=0), dirs_o)
    n = ranges.size
    ranges = ranges + rng.normal(0.0, 0.01, n)  # VLP-16: +-3 cm accuracy
    incidence = np.abs(np.take_along_axis(dirs_o, (face // 2)[:, None], axis=1)[:, 0])
    intensity = _FACE_REFLECTIVITY[face] * incidence * (1.0 + 0.05 * rng.standard_normal(n))
    positions = (dirs_s * ranges[:, None]).astype(np.float32).astype(np.float64)
    ring = np.argsort(np.argsort(_VLP16_ELEVATION_DEG)).astype(np.uint16)
    time_f32 = time_s.astype(np.float32)
    fields: dict[str, NDArray[np.generic]] = {
        "intensity": np.clip(intensity, 0.0, 255.0).astype(np.float32),
        "ring": np.tile(ring, _LIDAR_FIRINGS),
        "time": time_f32,
        # What decoding the Velodyne message gives back: the float32 time in float64 seconds.
        "time_offset_s": time_f32.astype(np.float64),
    }
    return ScanRecord(stamp_ns, "velodyne", PointCloud(positions, fields))


def _camera_rays(info: CameraInfoRecord) -> FloatArray:
    """Unit rays (H*W, 3) through the pixel centres, in the optical frame, row-major."""
    u, v = np.meshgrid(np.arange(info.width), np.arange(info.height))
    K = info.K
    x = (u.reshape(-1) - K[0, 2]) / K[0, 0]
    y = (v.reshape(-1) - K[1, 2]) / K[1, 1]
    rays = np.stack([x, y, np.ones_like(x)], axis=1)
    out: FloatArray = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    return out


def _view(t_s: float, frame: str, rays_c: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    R, p = _sensor_state(np.array([t_s]), frame)
    dirs = rays_c @ R[0].T
    ranges, _ = _ray_box(np.broadcast_to(p[0], dirs.shape), dirs)
    return p[0] + dirs * ranges[:, None], dirs, p[0]


def _thermal_image(
    t_s: float,
    stamp_ns: int,
    info: CameraInfoRecord,
    rays: FloatArray,
    faults: SampleFaults,
    rng: np.random.Generator,
) -> ImageRecord:
    hits, _, _ = _view(t_s, "thermal_optical_frame", rays)
    # Air is warmer near the ceiling; the hot spot and the pipe stand out of the wall.
    temp_c = 19.5 + 1.0 * hits[:, 2]
    d_hot = np.linalg.norm(hits - faults.hot_spot_m, axis=1)
    temp_c += 25.0 * np.exp(-0.5 * (d_hot / 0.15) ** 2)
    on_pipe_wall = hits[:, 1] > ROOM_MAX_M[1] - 1e-6
    temp_c += np.where(
        on_pipe_wall, 6.0 * np.exp(-0.5 * ((hits[:, 2] - faults.pipe_z_m) / 0.05) ** 2), 0.0
    )
    temp_c += rng.normal(0.0, 0.05, temp_c.size)  # NETD 50 mK
    centikelvin = np.rint((temp_c + 273.15) * 100.0).astype(np.uint16)
    pixels = centikelvin.reshape(info.height, info.width)
    return ImageRecord(stamp_ns, info.frame_id, "16UC1", pixels)


def _acoustic_image(
    t_s: float,
    stamp_ns: int,
    info: CameraInfoRecord,
    rays: FloatArray,
    faults: SampleFaults,
    rng: np.random.Generator,
) -> ImageRecord:
    _, dirs, origin = _view(t_s, "acoustic_optical_frame", rays)
    to_leak = faults.leak_m - origin
    distance = float(np.linalg.norm(to_leak))
    cos_angle = np.clip(dirs @ (to_leak / distance), -1.0, 1.0)
    # Beamforming blurs a point source into a blob a few degrees wide; level falls with distance.
    angle = np.arccos(cos_angle)
    source_db = 72.0 - 20.0 * math.log10(max(distance, 0.5))
    blob = np.exp(-0.5 * (angle / math.radians(4.0)) ** 2)
    power = 10.0 ** (38.0 / 10.0) + 10.0 ** (source_db / 10.0) * blob
    spl_db = 10.0 * np.log10(power) + rng.normal(0.0, 0.5, power.size)
    pixels = spl_db.astype(np.float32).reshape(info.height, info.width)
    return ImageRecord(stamp_ns, info.frame_id, "32FC1", pixels)


def _imu_chunk(
    t_s: FloatArray, stamps_ns: NDArray[np.int64], rng: np.random.Generator, bias: FloatArray
) -> list[ImuRecord]:
    h = 1e-3
    R_m, p_m = _sensor_state(t_s - h, "imu_link")
    R_0, p_0 = _sensor_state(t_s, "imu_link")
    R_p, p_p = _sensor_state(t_s + h, "imu_link")
    accel_o = (p_p - 2.0 * p_0 + p_m) / (h * h)
    accel_o[:, 2] += _GRAVITY_M_S2
    specific_force = np.einsum("nji,nj->ni", R_0, accel_o)
    R_rel = np.einsum("nji,njk->nik", R_m, R_p)
    skew = 0.5 * (R_rel - np.transpose(R_rel, (0, 2, 1)))
    omega = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1) / (2.0 * h)
    n = t_s.size
    omega = omega + bias[:3] + rng.normal(0.0, 0.003, (n, 3))
    specific_force = specific_force + bias[3:] + rng.normal(0.0, 0.03, (n, 3))
    q = np.asarray(R_to_quat_xyzw(R_0))
    return [
        ImuRecord(int(stamps_ns[i]), "imu_link", omega[i].copy(), specific_force[i].copy(), q[i])
        for i in range(n)
    ]


# --------------------------------------------------------------------------------------------
# streams


def _stamps(topic: str, duration_ns: int) -> NDArray[np.int64]:
    period, phase, _ = SCHEDULE[topic]
    return START_NS + np.arange(phase, duration_ns, period, dtype=np.int64)


def expected_counts(duration_s: float = 6.0) -> dict[str, int]:
    """Messages per topic in a sample recording of ``duration_s`` seconds."""
    duration_ns = _duration_ns(duration_s)
    counts = {topic: int(_stamps(topic, duration_ns).size) for topic in SCHEDULE}
    counts["/tf_static"] = 1
    return counts


def _duration_ns(duration_s: float) -> int:
    if not math.isfinite(duration_s) or duration_s <= 0:
        msg = f"duration_s must be a positive number of seconds, got {duration_s}"
        raise InputError(msg)
    return round(duration_s * S)


#: (log_ns, order, topic, record): heapq.merge orders by log time, then by stream order.
SampleItem = tuple[int, int, str, SensorRecord]


def _t_s(stamp_ns: int) -> float:
    return (stamp_ns - START_NS) / S


def _periodic(topic: str, duration_ns: int) -> Iterator[tuple[int, int]]:
    """(stamp_ns, log_ns) of each message of a topic."""
    delay = SCHEDULE[topic][2]
    for stamp in _stamps(topic, duration_ns).tolist():
        yield stamp, stamp + delay


def _lidar_stream(duration_ns: int, rng: np.random.Generator) -> Iterator[SampleItem]:
    for stamp, log in _periodic("/velodyne_points", duration_ns):
        yield log, 5, "/velodyne_points", _lidar_scan(_t_s(stamp), stamp, rng)


def _camera_stream(
    kind: str, duration_ns: int, faults: SampleFaults, rng: np.random.Generator
) -> Iterator[SampleItem]:
    if kind == "thermal":
        topic, info_topic, order = "/thermal/image_raw", "/thermal/camera_info", 6
        template = _camera_info(THERMAL_SIZE, THERMAL_FOV_DEG, "thermal_optical_frame", 0)
        render = _thermal_image
    else:
        topic, info_topic, order = "/acoustic/spl", "/acoustic/camera_info", 7
        template = _camera_info(ACOUSTIC_SIZE, ACOUSTIC_FOV_DEG, "acoustic_optical_frame", 0)
        render = _acoustic_image
    rays = _camera_rays(template)
    for stamp, log in _periodic(topic, duration_ns):
        # A driver publishes CameraInfo with the image's stamp, just before the image.
        yield log, order, info_topic, dataclasses.replace(template, stamp_ns=stamp)
        yield log, order, topic, render(_t_s(stamp), stamp, template, rays, faults, rng)


def _imu_stream(duration_ns: int, rng: np.random.Generator) -> Iterator[SampleItem]:
    bias = np.concatenate([rng.normal(0.0, 0.001, 3), rng.normal(0.0, 0.02, 3)])
    stamps = _stamps("/imu/data", duration_ns)
    delay = SCHEDULE["/imu/data"][2]
    for start in range(0, stamps.size, 100):
        chunk = stamps[start : start + 100]
        t_s = (chunk - START_NS).astype(np.float64) / S
        for rec in _imu_chunk(t_s, chunk, rng, bias):
            yield rec.stamp_ns + delay, 3, "/imu/data", rec


def _env_stream(duration_ns: int, rng: np.random.Generator) -> Iterator[SampleItem]:
    temps = _periodic("/env/temperature", duration_ns)
    hums = _periodic("/env/humidity", duration_ns)
    for (t_stamp, t_log), (h_stamp, h_log) in zip(temps, hums, strict=True):
        drift = math.sin(2.0 * math.pi * _t_s(t_stamp) / 600.0)
        value_c = 21.0 + 0.3 * drift + float(rng.normal(0.0, 0.02))
        yield (
            t_log,
            8,
            "/env/temperature",
            ScalarRecord(t_stamp, "base_link", value_c, 0.01, "temperature_c"),
        )
        value_rh = 0.45 - 0.02 * drift + float(rng.normal(0.0, 0.002))
        yield (
            h_log,
            8,
            "/env/humidity",
            ScalarRecord(h_stamp, "base_link", value_rh, 1e-4, "relative_humidity"),
        )


def _odom_stream(duration_ns: int) -> Iterator[SampleItem]:
    stamps = _stamps("/odom", duration_ns)
    delay = SCHEDULE["/odom"][2]
    for start in range(0, stamps.size, 500):
        chunk = stamps[start : start + 500]
        T = sample_T_odom_base((chunk - START_NS).astype(np.float64) / S)
        for i, stamp in enumerate(chunk.tolist()):
            tr = TransformRecord(stamp, "odom", "base_link", T[i])
            yield stamp + delay, 1, "/tf", TransformsRecord(stamp, (tr,))
            yield stamp + delay, 2, "/odom", tr


def _tf_static() -> TransformsRecord:
    return TransformsRecord(
        START_NS,
        tuple(
            TransformRecord(START_NS, "base_link", frame, T.copy(), static=True)
            for frame, T in EXTRINSICS.items()
        ),
    )


def sample_messages(duration_s: float = 6.0, *, seed: int = 0) -> Iterator[SampleItem]:
    """Every message of the sample recording as (log_ns, order, topic, record), in log order.

    Streams: one message is made at a time, so memory stays bounded for any duration.
    """
    duration_ns = _duration_ns(duration_s)
    faults = sample_faults(seed)
    lidar_rng, imu_rng, thermal_rng, acoustic_rng, env_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence([seed, 2]).spawn(5)
    )
    static: Iterator[SampleItem] = iter([(START_NS, 0, "/tf_static", _tf_static())])
    yield from heapq.merge(
        static,
        _odom_stream(duration_ns),
        _imu_stream(duration_ns, imu_rng),
        _lidar_stream(duration_ns, lidar_rng),
        _camera_stream("thermal", duration_ns, faults, thermal_rng),
        _camera_stream("acoustic", duration_ns, faults, acoustic_rng),
        _env_stream(duration_ns, env_rng),
        key=lambda item: (item[0], item[1]),
    )


#: (topic, msgtype, folder sensor name, latched).
SAMPLE_TOPICS: tuple[tuple[str, str, str | None, bool], ...] = (
    ("/tf_static", TF_MESSAGE, None, True),
    ("/tf", TF_MESSAGE, "tf", False),
    ("/odom", ODOMETRY, "odometry", False),
    ("/imu/data", IMU, "imu", False),
    ("/velodyne_points", POINTCLOUD2, "lidar", False),
    ("/thermal/image_raw", IMAGE, "thermal", False),
    ("/thermal/camera_info", CAMERA_INFO, "thermal", False),
    ("/acoustic/spl", IMAGE, "acoustic", False),
    ("/acoustic/camera_info", CAMERA_INFO, "acoustic", False),
    ("/env/temperature", TEMPERATURE, "env_temperature", False),
    ("/env/humidity", RELATIVE_HUMIDITY, "env_humidity", False),
)


def write_sample_recording(
    path: Path | str,
    *,
    format: RecordingFormat = "ros2-sqlite3",
    duration_s: float = 6.0,
    seed: int = 0,
    overwrite: bool = False,
) -> Path:
    """Write the sample recording (see the module docstring) and return its path.

    format: ``ros1`` (``path`` is the .bag file), ``ros2-sqlite3``, ``ros2-mcap`` or ``folder``
        (``path`` is the folder). About 6.6 MB per second of recording in a bag, almost all
        LiDAR (a folder twice that: its PLY files keep float64 positions and time offsets).
    The same ``seed`` and ``duration_s`` give byte-identical files.
    """
    with open_writer(path, format=format, overwrite=overwrite) as writer:
        for topic, msgtype, sensor, latched in SAMPLE_TOPICS:
            layout: LayoutName = "velodyne" if msgtype == POINTCLOUD2 else "generic"
            writer.add_topic(topic, msgtype, latched=latched, layout=layout, sensor=sensor)
        for log_ns, _, topic, record in sample_messages(duration_s, seed=seed):
            writer.write(topic, record, log_ns=log_ns)
    return Path(path)
