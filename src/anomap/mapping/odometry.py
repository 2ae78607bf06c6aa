"""LiDAR odometry: KISS-ICP's engine, set up for the site's scale, with an IMU rotation prior.

KISS-ICP (Vizzo et al. 2023) registers each sweep to a local voxel map with a robust
point-to-point ICP, after deskewing it with a constant-velocity model. ``KissICP.register_frame``
takes the previous frame-to-frame motion as both the deskewing motion and the initial guess;
TA-Mapping (Sec. 4.2) instead aligns scans "using the IMU data" first, then runs ICP. So
:class:`LidarOdometry` drives the same KISS-ICP components (``Preprocessor``, ``voxel_down_sample``,
``AdaptiveThreshold``, ``Registration``, ``VoxelHashMap``) in KISS-ICP's order, but with the
IMU's rotation (over the sweep for deskewing, between sweeps for the initial guess) in place of
the constant-velocity one, and with a gap-aware velocity model: a prediction over ``dt`` is the
last motion scaled by ``dt / dt_prev``, so dropped sweeps do not break it.

KISS-ICP's deskewing maps every point to the sensor frame at the *last* point's time (its
timestamps are min-max normalised and the motion applied is ``exp((s - 1) log(delta))``); its
poses are at that time. Trajectory stamps are sensor stamps, so :class:`RegisteredScan` also holds
the pose at the sweep's header stamp, moved back along the sweep's motion.

Frames: ``odom`` is the LiDAR frame at the end of the first sweep; ``T_odom_lidar`` is the LiDAR
in it. Heavy imports (kiss_icp) happen in :class:`LidarOdometry`.
"""

from __future__ import annotations

import math
import warnings
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.pointcloud import PointCloud
from anomap.core.records import ImuRecord, ScanRecord
from anomap.core.transforms import invert_T, rotation_angle_deg
from anomap.errors import DataQualityWarning, MappingError
from anomap.mapping.config import KeyframeConfig, LidarOdometryConfig
from anomap.mapping.imu import (
    ImuBuffer,
    gravity_levelling,
    relative_rotation,
    rotation_between,
    specific_force_sum,
    up_from_trajectory_forces,
)
from anomap.mapping.keyframes import Keyframe, KeyframeBuilder, resolve_keyframe_config
from anomap.mapping.map_builder import voxel_keys

FloatArray = NDArray[np.float64]
ProgressCallback = Callable[[int, int | None], None]

_NS = 1_000_000_000
#: A sweep whose registration and IMU disagree by more than this rate says nothing about the bias
#: (a bad match, a dropped sample): it does not update the estimate.
_MAX_BIAS_STEP_DEG_S = 10.0


# --------------------------------------------------------------------------------------------
# kernels


def scan_ranges(points: FloatArray) -> FloatArray:
    """Range of each point (N,) from the sensor origin; ``points: (N, 3)`` in the sensor frame."""
    out: FloatArray = np.linalg.norm(points, axis=1)
    return out


def resolve_lidar_config(
    config: LidarOdometryConfig, points: FloatArray, *, rings: int | None = None
) -> LidarOdometryConfig:
    """``config`` with its scale-dependent ``None`` fields set from a first scan (N, 3).

    The site's scale is the range distribution of the first sweep: the 95th percentile sets the
    voxel (``voxel_range_divisor``), the 99th the max range. KISS-ICP derives both from the
    sensor's nominal range instead, which indoors is ten times the site. ``rings``: the sweep's
    number of beams (distinct ``ring`` values), which sets ``max_points_per_voxel``, and
    ``accumulate_s`` (a single beam drawing a 3-D sweep is a prism scanner: accumulate).
    """
    ranges = scan_ranges(points)
    ranges = ranges[np.isfinite(ranges) & (ranges > config.min_range_m)]
    if ranges.size == 0:
        msg = "the first scan has no returns beyond min_range_m; cannot derive the site's scale"
        raise MappingError(msg)
    p95, p99 = (float(v) for v in np.percentile(ranges, [95.0, 99.0]))
    voxel = config.voxel_size_m
    if voxel is None:
        voxel = float(np.clip(p95 / config.voxel_range_divisor, 0.1, 1.0))
        voxel = round(voxel, 3)
    max_range = config.max_range_m
    if max_range is None:
        max_range = round(max(1.5 * p99, 10.0 * voxel), 2)
    threshold = config.initial_threshold_m or round(2.0 * voxel, 3)
    per_voxel = config.max_points_per_voxel
    if per_voxel is None:
        per_voxel = _DEFAULT_POINTS_PER_VOXEL if not rings else points_per_voxel(rings)
    accumulate = config.accumulate_s
    if accumulate is None:
        accumulate = NON_REPETITIVE_ACCUMULATE_S if rings == 1 else 0.0
    return config.model_copy(
        update={
            "accumulate_s": accumulate,
            "voxel_size_m": voxel,
            "max_range_m": max_range,
            "initial_threshold_m": threshold,
            "max_points_per_voxel": per_voxel,
        }
    )


_DEFAULT_POINTS_PER_VOXEL = 5
#: Seconds of sweeps registered together from a single-beam scanner (LidarOdometryConfig).
NON_REPETITIVE_ACCUMULATE_S = 0.4


def points_per_voxel(rings: int) -> int:
    """Local-map points per voxel for a LiDAR of ``rings`` beams (LidarOdometryConfig)."""
    return int(np.clip(round(80 / max(rings, 1)), 2, _DEFAULT_POINTS_PER_VOXEL))


def ring_count(scan: ScanRecord) -> int | None:
    """Distinct ``ring`` values of a sweep (None without the field)."""
    ring = scan.cloud.fields.get("ring")
    if ring is None or ring.ndim != 1 or ring.size == 0:
        return None
    return int(np.unique(ring).size)


def scale_motion(T: FloatArray, factor: float) -> FloatArray:
    """The rigid motion ``T`` (4, 4) scaled by ``factor``: rotation vector and translation times
    ``factor`` (constant linear and angular velocity, to first order in the coupling)."""
    from scipy.spatial.transform import Rotation

    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec(
        Rotation.from_matrix(T[:3, :3]).as_rotvec() * factor
    ).as_matrix()
    out[:3, 3] = T[:3, 3] * factor
    return out


def rotation_vector(R: FloatArray) -> FloatArray:
    """Rotation vector (3,) of the rotation matrix ``R`` (3, 3)."""
    from scipy.spatial.transform import Rotation

    out: FloatArray = Rotation.from_matrix(R).as_rotvec()
    return out


def predict_motion(
    last_delta: FloatArray,
    factor: float,
    R_lidar: FloatArray | None,
    T_base_lidar: FloatArray | None,
) -> FloatArray:
    """The LiDAR's motion (4, 4) over an interval ``factor`` times the last one.

    Constant velocity of the *body* (``base_link``), not of the LiDAR: a LiDAR mounted above
    the body's centre also moves with every roll and pitch of the body (the lever arm), which
    flips with each gait cycle and is no velocity to carry over. So the last motion is moved
    into the body frame, its translation scaled, the rotation set (``R_lidar``: the IMU's, in
    the LiDAR frame; None: the last rotation scaled), and the motion moved back.
    """
    if T_base_lidar is None:
        own = scale_motion(last_delta, factor)
        if R_lidar is not None:
            own[:3, :3] = R_lidar
        return own
    T_lidar_base = invert_T(T_base_lidar)
    body = T_base_lidar @ last_delta @ T_lidar_base
    pred = scale_motion(body, factor)
    if R_lidar is not None:
        R_bl = T_base_lidar[:3, :3]
        pred[:3, :3] = R_bl @ R_lidar @ R_bl.T
    out: FloatArray = T_lidar_base @ pred @ T_base_lidar
    return out


@dataclass(frozen=True, slots=True)
class PlaneTarget:
    """The local map with normals, for :func:`refine_point_to_plane`: Open3D's cloud (points
    and unit normals, odom frame), the map's size and the sensor pose T_odom_lidar (4, 4) it
    was built at (:meth:`LidarOdometry` reuses it for the next sweeps until the sensor has
    moved on or the map has changed)."""

    cloud: Any
    size: int
    T_odom_lidar: FloatArray


def plane_target(
    map_points: FloatArray, *, normals_radius_m: float, T_odom_lidar: FloatArray
) -> PlaneTarget:
    """``map_points: (M, 3)`` with normals fitted within ``normals_radius_m`` (at most 20
    neighbours: Open3D's hybrid search)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(map_points)))
    if map_points.shape[0] >= 20:
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(normals_radius_m, 20))
    return PlaneTarget(cloud, int(map_points.shape[0]), np.asarray(T_odom_lidar, dtype=np.float64))


def refine_point_to_plane(
    source: FloatArray,
    target: PlaneTarget,
    T_guess: FloatArray,
    *,
    max_distance_m: float,
    kernel_m: float,
    max_iterations: int = 10,
    min_surface_share: float = 0.02,
) -> FloatArray:
    """``T_guess`` (4, 4) refined by point-to-plane ICP (Open3D) of ``source: (N, 3)`` (sensor
    frame) against ``target`` (the map with normals, odom frame; :func:`plane_target`), with a
    Tukey kernel of ``kernel_m``.

    KISS-ICP's point-to-point residuals have components *along* a surface: on a large plane
    (a ceiling, a floor) they pull a sweep towards the map's stored samples of the same ring
    lines, i.e. towards no motion along the plane. Point-to-plane residuals have none, so
    along a plane only the structures across it (piers, girders, walls) decide. Returns
    ``T_guess`` when the map is too small to fit normals.
    """
    import open3d as o3d

    map_points = np.asarray(target.cloud.points)
    if map_points.shape[0] < 20 or source.shape[0] < 20:
        return T_guess
    reg = o3d.pipelines.registration
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(source)))
    result = reg.registration_icp(
        cloud,
        target.cloud,
        max_distance_m,
        np.asarray(T_guess, dtype=np.float64),
        reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=kernel_m)),
        reg.ICPConvergenceCriteria(max_iteration=max_iterations),
    )
    out: FloatArray = np.asarray(result.transformation, dtype=np.float64)
    if not np.isfinite(out).all():
        return T_guess
    # along a direction that (almost) no surface faces, point-to-plane sees nothing: keep the
    # guess's translation there (walls only: the height; a long tunnel: the axis)
    normals = np.asarray(target.cloud.normals)
    if normals.shape[0] != map_points.shape[0]:
        return out
    share = surface_share(
        source @ out[:3, :3].T + out[:3, 3], map_points, normals, max_distance_m=max_distance_m
    )
    if share is None:
        return T_guess
    w, v = share
    weak = v[:, w < min_surface_share]
    if weak.shape[1]:
        shift = out[:3, 3] - T_guess[:3, 3]
        out = out.copy()
        out[:3, 3] -= weak @ (weak.T @ shift)
    return out


def surface_share(
    points: FloatArray,
    map_points: FloatArray,
    map_normals: FloatArray,
    *,
    max_distance_m: float,
) -> tuple[FloatArray, FloatArray] | None:
    """How much of the surface under ``points: (N, 3)`` faces each direction: eigenvalues (3,),
    ascending, and eigenvectors (3, 3) (columns) of ``mean(n n^T)`` over the points' nearest
    map points within ``max_distance_m`` (``map_normals``: unit normals of ``map_points``).

    The translation block of the point-to-plane Hessian, per correspondence: a direction with
    a share near 0 is one no surface constrains (the height between walls only, the axis of a
    smooth tunnel). None without correspondences.
    """
    from scipy.spatial import cKDTree

    if points.shape[0] == 0 or map_points.shape[0] == 0:
        return None
    distance, nearest = cKDTree(map_points).query(points, distance_upper_bound=max_distance_m)
    hit = np.isfinite(distance)
    if not bool(hit.any()):
        return None
    n = map_normals[nearest[hit]]
    w, v = np.linalg.eigh(n.T @ n / n.shape[0])
    return w, v


def motion_rates(delta: FloatArray, dt_s: float) -> tuple[float, float]:
    """Speed (m/s) and turn rate (deg/s) of the motion ``delta`` (4, 4) over ``dt_s``."""
    dt = max(dt_s, 1e-6)
    return float(np.linalg.norm(delta[:3, 3])) / dt, float(rotation_angle_deg(delta[:3, :3])) / dt


def merge_sweeps(scans: Sequence[ScanRecord]) -> ScanRecord:
    """One sweep of the points of consecutive ``scans``, stamped at the first one's stamp.

    ``time_offset_s`` of each point is made relative to that stamp (a sweep without the field
    counts as measured at its stamp); ``ring`` is kept when every sweep has it, other fields
    are dropped (the odometry reads neither).
    """
    first = scans[0]
    positions = np.concatenate([s.cloud.positions for s in scans])
    offsets = []
    for s in scans:
        own = s.cloud.fields.get("time_offset_s")
        shift = (s.stamp_ns - first.stamp_ns) / _NS
        n = s.cloud.positions.shape[0]
        offsets.append(
            np.full(n, shift) if own is None else np.asarray(own, dtype=np.float64) + shift
        )
    fields: dict[str, NDArray[np.generic]] = {"time_offset_s": np.concatenate(offsets)}
    rings = [s.cloud.fields.get("ring") for s in scans]
    if all(r is not None for r in rings):
        fields["ring"] = np.concatenate([np.asarray(r) for r in rings if r is not None])
    return ScanRecord(first.stamp_ns, first.frame_id, PointCloud(positions, fields))


class Occupancy:
    """The voxels (of ``voxel_m``) that the registered sweeps have hit, as sorted int64 keys: a
    cheap check of how much of a new sweep lands on the map after registration."""

    def __init__(self, voxel_m: float) -> None:
        self.voxel_m = voxel_m
        self._keys = np.zeros(0, dtype=np.int64)

    def __len__(self) -> int:
        return int(self._keys.shape[0])

    def fraction(self, points: FloatArray) -> float:
        """Fraction of ``points: (N, 3)`` (odom frame) in an occupied voxel."""
        if points.shape[0] == 0 or self._keys.shape[0] == 0:
            return 0.0
        keys = voxel_keys(points, self.voxel_m)
        at = np.minimum(np.searchsorted(self._keys, keys), self._keys.shape[0] - 1)
        return float(np.mean(self._keys[at] == keys))

    def add(self, points: FloatArray) -> None:
        """Mark the voxels of ``points: (N, 3)`` (odom frame)."""
        keys = np.unique(voxel_keys(points, self.voxel_m))
        at = np.minimum(np.searchsorted(self._keys, keys), max(self._keys.shape[0] - 1, 0))
        new = keys if self._keys.shape[0] == 0 else keys[self._keys[at] != keys]
        if new.shape[0]:
            self._keys = np.insert(self._keys, np.searchsorted(self._keys, new), new)


# --------------------------------------------------------------------------------------------
# one sweep at a time


@dataclass(frozen=True, slots=True)
class RegisteredScan:
    """One registered sweep.

    stamp_ns: the sweep's header stamp; end_ns: its last point's time.
    T_odom_lidar: (4, 4) LiDAR pose at ``stamp_ns``; T_odom_lidar_end: at ``end_ns``.
    points_end: (M, 3) float64, the deskewed sweep downsampled to half a voxel, in the LiDAR
        frame at ``end_ns`` (what KISS-ICP adds to its map).
    imu_used: whether the IMU gave the rotation prior.
    """

    index: int
    stamp_ns: int
    end_ns: int
    T_odom_lidar: FloatArray
    T_odom_lidar_end: FloatArray
    points_end: FloatArray
    imu_used: bool


@dataclass(frozen=True, slots=True)
class SkippedScan:
    """A sweep that was not registered, and why (a DataQualityWarning is raised for it)."""

    index: int
    stamp_ns: int
    reason: Literal["too_few_points", "stamp_not_increasing"]
    detail: str


class LidarOdometry:
    """KISS-ICP's registration loop with an external rotation prior (see the module doc).

    config: a resolved :class:`LidarOdometryConfig` (:func:`resolve_lidar_config`).
    R_level_odom: (3, 3) gravity levelling of the odom frame, for ``z_limits_m``.
    T_base_lidar: (4, 4) the LiDAR on the body; with it the motion model is the body's
        (:func:`predict_motion`), without it the LiDAR's.
    """

    def __init__(
        self,
        config: LidarOdometryConfig,
        *,
        R_level_odom: FloatArray | None = None,
        T_base_lidar: FloatArray | None = None,
    ) -> None:
        from kiss_icp.config import KISSConfig  # type: ignore[import-untyped]
        from kiss_icp.mapping import get_voxel_hash_map  # type: ignore[import-untyped]
        from kiss_icp.preprocess import get_preprocessor  # type: ignore[import-untyped]
        from kiss_icp.registration import get_registration  # type: ignore[import-untyped]
        from kiss_icp.threshold import get_threshold_estimator  # type: ignore[import-untyped]

        if config.voxel_size_m is None or config.max_range_m is None:
            msg = "LidarOdometry needs a resolved config (resolve_lidar_config)"
            raise MappingError(msg)
        self.config = config
        kiss = KISSConfig()
        kiss.data.max_range = config.max_range_m
        kiss.data.min_range = config.min_range_m
        kiss.data.deskew = config.deskew
        kiss.mapping.voxel_size = config.voxel_size_m
        kiss.mapping.max_points_per_voxel = config.max_points_per_voxel or _DEFAULT_POINTS_PER_VOXEL
        kiss.adaptive_threshold.initial_threshold = config.initial_threshold_m or 2.0
        kiss.adaptive_threshold.min_motion_th = config.min_motion_m
        kiss.registration.max_num_threads = config.threads
        self._preprocessor = get_preprocessor(kiss)
        self._registration = get_registration(kiss)
        self._threshold = get_threshold_estimator(kiss)
        self._local_map = get_voxel_hash_map(kiss)
        self._voxel = config.voxel_size_m
        self._occupancy = Occupancy(config.voxel_size_m)
        self._R_level_odom = np.eye(3) if R_level_odom is None else R_level_odom
        self._T_base_lidar = T_base_lidar
        self.last_pose = np.eye(4)  # T_odom_lidar at the end of the last sweep
        self._plane: PlaneTarget | None = None
        self.last_delta = np.eye(4)  # its motion over the last interval
        self._last_end_ns: int | None = None
        self._last_dt_s = 0.1
        self.registered = 0

    @property
    def last_end_ns(self) -> int | None:
        return self._last_end_ns

    @property
    def last_dt_s(self) -> float:
        """Time between the last two registered sweeps."""
        return self._last_dt_s

    def pose_before(
        self,
        T_end: FloatArray,
        end_ns: int,
        t_ns: int,
        *,
        rotation_prior: Callable[[int, int], FloatArray | None] | None = None,
    ) -> FloatArray:
        """The LiDAR pose (4, 4) at ``t_ns`` <= ``end_ns``, moved back from ``T_end`` (the pose at
        ``end_ns``) along the last estimated motion, with the IMU's rotation when given."""
        back_s = (end_ns - t_ns) / _NS
        if back_s <= 0:
            return T_end.copy()
        R_back = rotation_prior(t_ns, end_ns) if rotation_prior is not None else None
        motion = predict_motion(
            self.last_delta, back_s / self._last_dt_s, R_back, self._T_base_lidar
        )
        out: FloatArray = T_end @ invert_T(motion)
        return out

    def _plane_target(self, T_odom_lidar: FloatArray) -> PlaneTarget:
        """The local map with normals for the point-to-plane step. Fitting normals to the
        whole local map is most of that step's cost, and between two sweeps the map changes
        only at its edge, so the last target is reused until the sensor has moved a voxel or
        turned 2 deg from where it was built, or the map's size changed by 5 % (then rebuilt).
        A reused target lacks only the newest points at the map's edge: the source points
        there find no correspondence and do not count."""
        points = np.asarray(self._local_map.point_cloud(), dtype=np.float64)
        last = self._plane
        if last is not None:
            moved = float(np.linalg.norm(T_odom_lidar[:3, 3] - last.T_odom_lidar[:3, 3]))
            turned = float(rotation_angle_deg(last.T_odom_lidar[:3, :3].T @ T_odom_lidar[:3, :3]))
            if (
                moved <= 1.0 * self._voxel
                and turned <= 2.0
                and abs(points.shape[0] - last.size) <= 0.05 * last.size
            ):
                return last
        self._plane = plane_target(
            points, normals_radius_m=2.0 * self._voxel, T_odom_lidar=T_odom_lidar
        )
        return self._plane

    def register(
        self,
        scan: ScanRecord,
        *,
        index: int,
        rotation_prior: Callable[[int, int], FloatArray | None] | None = None,
    ) -> RegisteredScan | SkippedScan:
        """Register one sweep; raise MappingError when the odometry is lost.

        rotation_prior: ``(t0_ns, t1_ns) -> R_lidar(t0)_lidar(t1)`` (3, 3), or None where it
            does not know (then the constant-velocity rotation is used).
        """
        cfg = self.config
        points = scan.cloud.positions
        offsets = scan.cloud.fields.get("time_offset_s")
        times = np.asarray(offsets, dtype=np.float64) if offsets is not None else None
        ranges = scan_ranges(points)
        keep = np.isfinite(ranges) & (ranges >= cfg.min_range_m)
        if cfg.max_range_m is not None:
            keep &= ranges <= cfg.max_range_m
        if int(keep.sum()) < cfg.min_points:
            return SkippedScan(
                index,
                scan.stamp_ns,
                "too_few_points",
                f"{int(keep.sum())} returns in range, fewer than min_points={cfg.min_points}",
            )
        if not bool(keep.all()):
            points = points[keep]
            times = times[keep] if times is not None else None
        use_times = times is not None and cfg.deskew and float(np.ptp(times)) > 0
        t_min_ns = end_ns = scan.stamp_ns
        if use_times and times is not None:
            t_min_ns += round(float(times.min()) * _NS)
            end_ns += round(float(times.max()) * _NS)
        span_s = (end_ns - t_min_ns) / _NS

        # 1. time since the last sweep: not increasing -> skip, a jump too long -> lost
        if self._last_end_ns is not None:
            dt_s = (end_ns - self._last_end_ns) / _NS
            if dt_s <= 0:
                return SkippedScan(
                    index,
                    scan.stamp_ns,
                    "stamp_not_increasing",
                    f"its stamp is {-dt_s:.3f} s before the previous scan's end",
                )
            if dt_s > cfg.max_time_jump_s:
                msg = (
                    f"odometry lost at scan {index} (stamp {scan.stamp_ns} ns): {dt_s:.2f} s "
                    f"since the last registered scan, more than max_time_jump_s="
                    f"{cfg.max_time_jump_s} s, and the robot may have moved anywhere meanwhile; "
                    "split the recording at the gap, or raise "
                    "lidar_odometry.max_time_jump_s if it stood still"
                )
                raise MappingError(msg)
        else:
            dt_s = self._last_dt_s

        # 2. motion prediction: constant velocity scaled to the gap, rotation from the IMU
        first = self._last_end_ns is None
        R_sweep = R_step = None
        imu_used = False
        if rotation_prior is not None:
            R_sweep = rotation_prior(t_min_ns, end_ns) if use_times else np.eye(3)
            R_step = None if first else rotation_prior(self._last_end_ns or 0, end_ns)
            imu_used = R_sweep is not None and (first or R_step is not None)
            if not imu_used:
                R_sweep = R_step = None
        T_bl = self._T_base_lidar
        delta_pred = (
            np.eye(4)
            if first
            else predict_motion(self.last_delta, dt_s / self._last_dt_s, R_step, T_bl)
        )
        delta_sweep = (
            np.eye(4)
            if first
            else predict_motion(self.last_delta, span_s / self._last_dt_s, R_sweep, T_bl)
        )
        if first and R_sweep is not None:
            delta_sweep[:3, :3] = R_sweep
        initial_guess = self.last_pose @ delta_pred

        # 3. deskew (KISS-ICP: to the last point's time), 4. optional floor/ceiling filter
        if use_times:
            frame = self._preprocessor.preprocess(points, times, delta_sweep)
        else:
            frame = self._preprocessor.preprocess(points, np.zeros(0), np.eye(4))
        registration_frame = frame
        if cfg.z_limits_m is not None:
            R = self._R_level_odom @ initial_guess[:3, :3]
            z = frame @ R[2]
            band = (z >= cfg.z_limits_m[0]) & (z <= cfg.z_limits_m[1])
            registration_frame = frame[band]

        # 5. voxelize, 6. ICP against the local map (KISS-ICP's register_frame)
        from kiss_icp.voxelization import voxel_down_sample  # type: ignore[import-untyped]

        frame_downsample = voxel_down_sample(frame, self._voxel * 0.5)
        source = voxel_down_sample(registration_frame, self._voxel * 1.5)
        if source.shape[0] < cfg.min_points // 4:
            return SkippedScan(
                index,
                scan.stamp_ns,
                "too_few_points",
                f"{source.shape[0]} points left for registration after filtering",
            )
        sigma = self._threshold.get_threshold()
        new_pose = self._registration.align_points_to_map(
            points=source,
            voxel_map=self._local_map,
            initial_guess=initial_guess,
            max_correspondance_distance=3.0 * sigma,
            kernel=sigma,
        )
        new_pose = np.asarray(new_pose, dtype=np.float64)
        if cfg.point_to_plane and np.isfinite(new_pose).all():
            new_pose = refine_point_to_plane(
                source,
                self._plane_target(new_pose),
                new_pose,
                max_distance_m=3.0 * sigma,
                kernel_m=sigma,
            )

        # 7. a plausible motion (and the IMU's rotation), or the track is lost
        delta = invert_T(self.last_pose) @ new_pose if np.isfinite(new_pose).all() else None
        if delta is None:
            msg = (
                f"odometry lost at scan {index} (stamp {scan.stamp_ns} ns): ICP returned a "
                "non-finite pose; check the scan for corrupt points"
            )
            raise MappingError(msg)
        if not first and imu_used and rotation_prior is not None:
            disagreement = float(rotation_angle_deg(delta_pred[:3, :3].T @ delta[:3, :3]))
            if disagreement > cfg.max_imu_disagreement_deg:
                msg = (
                    f"odometry lost at scan {index} (stamp {scan.stamp_ns} ns): registration "
                    f"turned {disagreement:.1f} deg away from the IMU's rotation "
                    f"(max_imu_disagreement_deg={cfg.max_imu_disagreement_deg}); the scan "
                    "matched the wrong place (too few structures in view, or a jump in the "
                    "data); check the recording there, or use --poses recording"
                )
                raise MappingError(msg)
        if not first:
            speed, turn = motion_rates(delta, dt_s)
            if speed > cfg.max_speed_m_s or turn > cfg.max_turn_rate_deg_s:
                msg = (
                    f"odometry lost at scan {index} (stamp {scan.stamp_ns} ns): registration "
                    f"implies {speed:.1f} m/s and {turn:.0f} deg/s (limits: max_speed_m_s="
                    f"{cfg.max_speed_m_s}, max_turn_rate_deg_s={cfg.max_turn_rate_deg_s}); "
                    "the scan matched the wrong place (too few structures in view, or a jump "
                    "in the data); check the recording there, or use --poses recording"
                )
                raise MappingError(msg)

        # 8. the sweep must land on the map it was registered to
        moved = source @ new_pose[:3, :3].T + new_pose[:3, 3]
        overlap = self._occupancy.fraction(moved) if len(self._occupancy) else 1.0
        if overlap < cfg.min_scan_overlap:
            msg = (
                f"odometry lost at scan {index} (stamp {scan.stamp_ns} ns): after registration "
                f"only {overlap:.0%} of the scan lies on the map (lidar_odometry."
                f"min_scan_overlap={cfg.min_scan_overlap:.0%}); the scan matched the wrong place "
                "(too few structures in view, or a jump in the data): check the recording "
                "there, or use --poses recording"
            )
            raise MappingError(msg)

        # 9. update: threshold model, local map, velocity, pose (KISS-ICP's order)
        self._occupancy.add(frame_downsample @ new_pose[:3, :3].T + new_pose[:3, 3])
        self._threshold.update_model_deviation(invert_T(initial_guess) @ new_pose)
        self._local_map.update(frame_downsample, new_pose)
        if not first:
            self.last_delta = delta
            self._last_dt_s = dt_s
        self.last_pose = new_pose
        self._last_end_ns = end_ns
        self.registered += 1

        # the pose at the header stamp: back along the sweep's estimated motion
        prior_used = rotation_prior if imu_used else None
        T_stamp = self.pose_before(new_pose, end_ns, scan.stamp_ns, rotation_prior=prior_used)
        return RegisteredScan(
            index, scan.stamp_ns, end_ns, T_stamp, new_pose, frame_downsample, imu_used
        )


# --------------------------------------------------------------------------------------------
# a recording's sweeps


@dataclass(frozen=True, slots=True)
class OdometryStats:
    """What happened during odometry: counts of registered/skipped sweeps and IMU use."""

    scans: int
    registered: int
    skipped_empty: int
    skipped_time: int
    imu_used: int
    imu_samples: int
    seconds: float

    def to_json(self) -> dict[str, Any]:
        return {
            "scans": self.scans,
            "registered": self.registered,
            "skipped_empty": self.skipped_empty,
            "skipped_time": self.skipped_time,
            "imu_used": self.imu_used,
            "imu_samples": self.imu_samples,
            "seconds": round(self.seconds, 3),
        }


@dataclass(frozen=True, slots=True)
class LidarOdometryResult:
    """Odometry of a whole recording.

    stamps_ns: (S,) sensor stamps of the registered sweeps; T_odom_lidar: (S, 4, 4) at them.
    R_level_odom: (3, 3) gravity levelling of the odom frame (identity without an IMU).
    keyframes: the pose-graph nodes with their submaps.
    config: the resolved odometry config; keyframe_config likewise.
    """

    stamps_ns: NDArray[np.int64]
    T_odom_lidar: FloatArray
    R_level_odom: FloatArray
    keyframes: tuple[Keyframe, ...]
    config: LidarOdometryConfig
    keyframe_config: KeyframeConfig
    stats: OdometryStats
    scan_indices: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))


def run_lidar_odometry(
    records: Iterable[ScanRecord | ImuRecord],
    *,
    config: LidarOdometryConfig,
    keyframe_config: KeyframeConfig,
    T_base_lidar: FloatArray,
    T_base_imu: FloatArray | None,
    progress: ProgressCallback | None = None,
    total_scans: int | None = None,
) -> LidarOdometryResult:
    """LiDAR odometry over a stream of sweeps and IMU samples (in log order).

    Sweeps wait (at most ``imu_wait_scans``) for the IMU to cover them. Recoverable bad input
    (sweeps without points, stamps that go back, an IMU that is missing or lags) draws a
    DataQualityWarning; a lost track raises MappingError naming the scan and stamp.
    """
    import time

    started = time.perf_counter()
    imu = ImuBuffer()
    pending: deque[tuple[int, ScanRecord]] = deque()
    odometry: LidarOdometry | None = None
    builder: KeyframeBuilder | None = None
    resolved = config
    resolved_kf = keyframe_config
    R_lidar_imu = None
    if T_base_imu is not None:
        R_lidar_imu = (invert_T(T_base_lidar) @ T_base_imu)[:3, :3]
    stamps: list[int] = []
    poses: list[FloatArray] = []
    indices: list[int] = []
    skipped: dict[str, list[SkippedScan]] = {"too_few_points": [], "stamp_not_increasing": []}
    imu_used = 0
    n_scans = 0
    R_level_odom = np.eye(3)
    # the first registered frame: its end pose, end stamp and (pose index, stamp) of its sweeps
    first_frame: list[Any] = [np.eye(4), 0, []]
    pending_frame: list[tuple[int, ScanRecord]] = []  # sweeps waiting to be accumulated
    frames = [0, 0]  # frames registered, and with the IMU's rotation
    force_state: list[Any] = [np.zeros(3), np.iinfo(np.int64).min]  # sum in odom, last stamp
    period = [np.iinfo(np.int64).max]  # the shortest time between registered sweeps
    gaps: list[tuple[float, int, int]] = []  # (seconds, scan index, stamp) of bridged jumps
    gyro_bias = np.zeros(3)  # running estimate of the gyro's bias (IMU frame, rad/s)

    def imu_mode() -> Literal["orientation", "gyro"] | None:
        if config.imu_rotation == "none" or R_lidar_imu is None or len(imu) == 0:
            return None
        has_q = imu.series().orientation_xyzw is not None
        if config.imu_rotation == "orientation":
            return "orientation" if has_q else "gyro"
        if config.imu_rotation == "gyro":
            return "gyro"
        return "orientation" if has_q else "gyro"

    def prior(t0: int, t1: int) -> FloatArray | None:
        mode = imu_mode()
        if mode is None or R_lidar_imu is None:
            return None
        bias = gyro_bias if mode == "gyro" and config.gyro_bias_gain > 0 else None
        R = relative_rotation(imu.series(), t0, t1, mode=mode, gyro_bias_rad_s=bias)
        if R is None:
            return None
        out: FloatArray = R_lidar_imu @ R @ R_lidar_imu.T
        return out

    def process(index: int, scan: ScanRecord) -> None:
        nonlocal odometry, builder, resolved, resolved_kf, imu_used, R_level_odom
        if odometry is None:
            finite = scan.cloud.positions[np.isfinite(scan.cloud.positions).all(axis=1)]
            if finite.shape[0] < config.min_points:
                skipped["too_few_points"].append(
                    SkippedScan(index, scan.stamp_ns, "too_few_points", "before the first scan")
                )
                return
            resolved = resolve_lidar_config(config, finite, rings=ring_count(scan))
            resolved_kf = resolve_keyframe_config(
                keyframe_config, voxel_m=float(resolved.voxel_size_m or 0.2)
            )
            if R_lidar_imu is not None and len(imu):
                R_level_imu = gravity_levelling(imu.series(), scan.stamp_ns)
                if R_level_imu is not None:
                    R_level_odom = R_level_imu @ R_lidar_imu.T
            odometry = LidarOdometry(resolved, R_level_odom=R_level_odom, T_base_lidar=T_base_lidar)
            builder = KeyframeBuilder(resolved_kf, R_level_odom=R_level_odom)
        members = [(index, scan)]
        if resolved.accumulate_s:
            pending_frame.append((index, scan))
            first_scan = pending_frame[0][1]
            if sweep_end_ns(scan) - first_scan.stamp_ns < 0.9 * resolved.accumulate_s * _NS:
                return
            members = list(pending_frame)
            pending_frame.clear()
        register_frame(members)

    def register_frame(members: list[tuple[int, ScanRecord]]) -> None:
        nonlocal imu_used
        assert odometry is not None and builder is not None
        index = members[0][0]
        scan = members[0][1] if len(members) == 1 else merge_sweeps([m[1] for m in members])
        previous_end = odometry.last_end_ns
        result = odometry.register(scan, index=index, rotation_prior=prior)
        if isinstance(result, SkippedScan):
            skipped[result.reason].append(result)
            return
        if previous_end is not None and result.imu_used:
            update_gyro_bias(previous_end, result.end_ns, odometry.last_delta[:3, :3])
        used_prior = prior if result.imu_used else None
        if odometry.registered == 2:
            # the first frame's stamp poses needed a velocity, known only now
            T_end, end_ns, firsts = first_frame
            for k, stamp_ns in firsts:
                poses[k] = odometry.pose_before(T_end, end_ns, stamp_ns, rotation_prior=prior)
        elif odometry.registered == 1:
            first_frame[:] = [
                result.T_odom_lidar_end,
                result.end_ns,
                [(len(poses) + k, m[1].stamp_ns) for k, m in enumerate(members)],
            ]
        builder.add(result)
        for member_index, member in members:
            if stamps:
                gap = member.stamp_ns - stamps[-1]
                period[0] = min(period[0], gap)
                if gap > 2.5 * period[0]:
                    gaps.append((gap / _NS, member_index, member.stamp_ns))
            stamps.append(member.stamp_ns)
            poses.append(
                result.T_odom_lidar
                if len(members) == 1
                else odometry.pose_before(
                    result.T_odom_lidar_end,
                    result.end_ns,
                    member.stamp_ns,
                    rotation_prior=used_prior,
                )
            )
            indices.append(member_index)
        imu_used += len(members) * int(result.imu_used)
        frames[0] += 1
        frames[1] += int(result.imu_used)
        if R_lidar_imu is not None and len(imu):
            # gravity over the whole run: the IMU's forces turned into the odometry frame
            f_sum, count = specific_force_sum(imu.series(), force_state[1], result.end_ns)
            if count:
                force_state[0] = force_state[0] + result.T_odom_lidar_end[:3, :3] @ (
                    R_lidar_imu @ f_sum
                )
            force_state[1] = result.end_ns
        if progress is not None:
            progress(members[-1][0] + 1, total_scans)
        imu.drop_before(result.end_ns - 2 * _NS)

    def update_gyro_bias(t0: int, t1: int, R_registered: FloatArray) -> None:
        # the bias that turns the IMU's rotation between the sweeps into the registration's
        nonlocal gyro_bias
        if imu_mode() != "gyro" or R_lidar_imu is None or config.gyro_bias_gain <= 0:
            return
        R_pred = prior(t0, t1)
        dt = (t1 - t0) / _NS
        if R_pred is None or dt <= 0:
            return
        residual = R_lidar_imu.T @ rotation_vector(R_pred.T @ R_registered) / dt
        if float(np.linalg.norm(residual)) < math.radians(_MAX_BIAS_STEP_DEG_S):
            gyro_bias = gyro_bias - config.gyro_bias_gain * residual

    def ready(scan: ScanRecord) -> bool:
        if R_lidar_imu is None or config.imu_rotation == "none":
            return True
        offsets = scan.cloud.fields.get("time_offset_s")
        end = scan.stamp_ns + (round(float(np.max(offsets)) * _NS) if offsets is not None else 0)
        return imu.covers(end)

    for record in records:
        if isinstance(record, ImuRecord):
            imu.add(record)
        elif isinstance(record, ScanRecord):
            pending.append((n_scans, record))
            n_scans += 1
        else:
            continue
        while pending and (ready(pending[0][1]) or len(pending) > config.imu_wait_scans):
            process(*pending.popleft())
    while pending:
        process(*pending.popleft())
    if pending_frame:
        register_frame(list(pending_frame))

    # what was skipped, once per kind
    if T_base_imu is None and config.imu_rotation != "none":
        warnings.warn(
            "no IMU in the rig (or it has no extrinsics): the odometry's rotation prior is "
            "constant velocity, less robust to fast turns; add the IMU to the rig",
            DataQualityWarning,
            stacklevel=2,
        )
    elif T_base_imu is not None and imu_mode() is None and config.imu_rotation != "none":
        warnings.warn(
            "the rig's IMU sent no samples: the odometry's rotation prior is constant velocity",
            DataQualityWarning,
            stacklevel=2,
        )
    for reason, items in skipped.items():
        if items:
            what = "had too few points" if reason == "too_few_points" else "went back in time"
            warnings.warn(
                f"{len(items)} of {n_scans} scans {what} and were skipped (first: scan "
                f"{items[0].index}, stamp {items[0].stamp_ns} ns: {items[0].detail})",
                DataQualityWarning,
                stacklevel=2,
            )
    if gaps:
        worst = max(gaps)
        warnings.warn(
            f"{len(gaps)} time jump(s) between scans were bridged by the IMU rotation and the "
            f"constant-velocity motion (longest {worst[0]:.2f} s, before scan {worst[1]} at "
            f"stamp {worst[2]} ns); check the recording for dropped messages",
            DataQualityWarning,
            stacklevel=2,
        )
    if imu.dropped:
        warnings.warn(
            f"{imu.dropped} IMU samples were not after the previous one and were dropped",
            DataQualityWarning,
            stacklevel=2,
        )
    if odometry is None or builder is None or not stamps:
        msg = (
            f"no scan could be registered ({n_scans} scans in the recording, all without "
            "enough points); check the LiDAR topic and its driver"
        )
        raise MappingError(msg)
    mode = imu_mode()
    if mode is not None and registered_without_imu(frames[1], frames[0]):
        warnings.warn(
            f"the IMU covered only {imu_used} of {len(stamps)} scans (gaps or lag); the others "
            "used the constant-velocity rotation",
            DataQualityWarning,
            stacklevel=2,
        )
    keyframes = builder.finish()
    up = up_from_trajectory_forces(force_state[0]) if imu_used else None
    if up is not None:
        R_level_odom = rotation_between(up, np.array([0.0, 0.0, 1.0]))
    stats = OdometryStats(
        scans=n_scans,
        registered=len(stamps),
        skipped_empty=len(skipped["too_few_points"]),
        skipped_time=len(skipped["stamp_not_increasing"]),
        imu_used=imu_used,
        imu_samples=len(imu),
        seconds=time.perf_counter() - started,
    )
    return LidarOdometryResult(
        stamps_ns=np.asarray(stamps, dtype=np.int64),
        T_odom_lidar=np.stack(poses),
        R_level_odom=R_level_odom,
        keyframes=keyframes,
        config=resolved,
        keyframe_config=resolved_kf,
        stats=stats,
        scan_indices=np.asarray(indices, dtype=np.int64),
    )


def sweep_end_ns(scan: ScanRecord) -> int:
    """The time of a sweep's last point (its stamp without per-point times)."""
    offsets = scan.cloud.fields.get("time_offset_s")
    if offsets is None or offsets.size == 0:
        return scan.stamp_ns
    return scan.stamp_ns + round(float(np.nanmax(offsets)) * _NS)


def registered_without_imu(imu_used: int, registered: int) -> bool:
    """Whether enough scans went without the IMU to say so (more than 5% and the first two)."""
    missing = registered - imu_used
    return missing > max(2, math.ceil(0.05 * registered))
