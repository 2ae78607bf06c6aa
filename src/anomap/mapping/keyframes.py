"""Keyframes: the pose-graph nodes, each holding a submap of the sweeps from it to the next.

Charron et al. (Sec. 3.1) compare revisits on "many neighbouring scans" aggregated into a dense map;
here every keyframe aggregates its own sweeps (deskewed, at odometry poses) into a voxel submap in
its frame, and loop closure aggregates neighbouring keyframes on top. A new keyframe is also a
health check of the odometry: its first sweep must overlap the submaps behind it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from anomap.core.transforms import invert_T, rotation_angle_deg
from anomap.errors import MappingError
from anomap.mapping.config import KeyframeConfig

FloatArray = NDArray[np.float64]

#: Sweep points compared with the submaps behind a new keyframe (a random subset is enough).
_OVERLAP_SAMPLE = 2000
#: Keyframes behind a new one whose submaps it is compared with.
_OVERLAP_KEYFRAMES = 3


class SweepLike(Protocol):
    """What a keyframe needs of a registered sweep (odometry.RegisteredScan, or a depth frame)."""

    @property
    def index(self) -> int: ...
    @property
    def stamp_ns(self) -> int: ...
    @property
    def T_odom_lidar(self) -> FloatArray: ...
    @property
    def T_odom_lidar_end(self) -> FloatArray: ...
    @property
    def points_end(self) -> FloatArray: ...


@dataclass(frozen=True, slots=True)
class Keyframe:
    """A pose-graph node.

    scan_index / stamp_ns: the sweep it starts at (sensor stamp); T_odom_sensor: (4, 4) the
    sensor's odometry pose there; points: (M, 3) float32 submap in the sensor frame at
    ``stamp_ns``; travel_m: odometry path length up to it.
    """

    id: int
    scan_index: int
    stamp_ns: int
    T_odom_sensor: FloatArray
    points: NDArray[np.float32]
    travel_m: float


def resolve_keyframe_config(config: KeyframeConfig, *, voxel_m: float) -> KeyframeConfig:
    """``config`` with ``None`` sizes set from the odometry's (resolved) voxel."""
    voxel = voxel_m
    return config.model_copy(
        update={
            "distance_m": config.distance_m or round(2.5 * voxel, 3),
            "submap_voxel_m": config.submap_voxel_m or round(0.5 * voxel, 3),
        }
    )


def voxel_downsample(points: FloatArray, voxel_m: float) -> FloatArray:
    """One point per voxel of ``voxel_m`` (KISS-ICP's kernel) of ``points: (N, 3)``."""
    from kiss_icp.voxelization import voxel_down_sample  # type: ignore[import-untyped]

    if points.shape[0] == 0:
        return points
    out: FloatArray = voxel_down_sample(np.ascontiguousarray(points, dtype=np.float64), voxel_m)
    return out


def overlap_fraction(
    points: FloatArray, reference: FloatArray, *, distance_m: float, sample: int = _OVERLAP_SAMPLE
) -> float:
    """Fraction of ``points: (N, 3)`` within ``distance_m`` of ``reference: (M, 3)``."""
    from scipy.spatial import cKDTree

    if points.shape[0] == 0 or reference.shape[0] == 0:
        return 0.0
    if points.shape[0] > sample:
        pick = np.linspace(0, points.shape[0] - 1, sample).astype(np.intp)
        points = points[pick]
    d, _ = cKDTree(reference).query(points, k=1, distance_upper_bound=distance_m)
    return float(np.mean(np.isfinite(d)))


class KeyframeBuilder:
    """Cuts registered sweeps into keyframes (by distance or angle) and aggregates submaps."""

    def __init__(self, config: KeyframeConfig, *, R_level_odom: FloatArray | None = None) -> None:
        if config.distance_m is None or config.submap_voxel_m is None:
            msg = "KeyframeBuilder needs a resolved config (resolve_keyframe_config)"
            raise MappingError(msg)
        self.config = config
        self.R_level_odom = np.eye(3) if R_level_odom is None else R_level_odom
        self._done: list[Keyframe] = []
        self._current: tuple[int, int, FloatArray, float] | None = None  # scan, stamp, T, travel
        self._parts: list[FloatArray] = []
        self._travel = 0.0
        self._last_position: FloatArray | None = None

    def add(self, sweep: SweepLike) -> None:
        """Add one registered sweep; raises MappingError when it does not overlap the map."""
        position = sweep.T_odom_lidar[:3, 3]
        if self._last_position is not None:
            self._travel += float(np.linalg.norm(position - self._last_position))
        self._last_position = position.copy()
        if self._current is None or self._is_new_keyframe(sweep.T_odom_lidar):
            self._finish_current()
            self._check_overlap(sweep)
            self._current = (sweep.index, sweep.stamp_ns, sweep.T_odom_lidar.copy(), self._travel)
        _, _, T_odom_kf, _ = self._current
        T_kf_end = invert_T(T_odom_kf) @ sweep.T_odom_lidar_end
        pts = sweep.points_end @ T_kf_end[:3, :3].T + T_kf_end[:3, 3]
        self._parts.append(pts)
        if sum(p.shape[0] for p in self._parts) > 400_000:
            self._parts = [voxel_downsample(np.concatenate(self._parts), self._voxel)]

    @property
    def _voxel(self) -> float:
        return float(self.config.submap_voxel_m or 0.1)

    def _is_new_keyframe(self, T_odom_lidar: FloatArray) -> bool:
        assert self._current is not None
        T_rel = invert_T(self._current[2]) @ T_odom_lidar
        distance = float(np.linalg.norm(T_rel[:3, 3]))
        angle = float(rotation_angle_deg(T_rel[:3, :3]))
        return distance >= float(self.config.distance_m or 0.5) or angle >= self.config.angle_deg

    def _check_overlap(self, sweep: SweepLike) -> None:
        if not self._done:
            return
        reference = np.concatenate(
            [
                kf.points.astype(np.float64) @ kf.T_odom_sensor[:3, :3].T + kf.T_odom_sensor[:3, 3]
                for kf in self._done[-_OVERLAP_KEYFRAMES:]
            ]
        )
        T = sweep.T_odom_lidar_end
        pts = sweep.points_end @ T[:3, :3].T + T[:3, 3]
        fraction = overlap_fraction(pts, reference, distance_m=3.0 * self._voxel)
        if fraction < self.config.min_overlap:
            msg = (
                f"odometry lost at scan {sweep.index} (stamp {sweep.stamp_ns} ns): after "
                f"registration only {fraction:.0%} of the scan lies on the map behind it "
                f"(keyframes.min_overlap={self.config.min_overlap:.0%}); the scan slid or "
                "jumped (a featureless place, fast motion, or a jump in the data): check the "
                "recording there, or use --poses recording"
            )
            raise MappingError(msg)

    def _finish_current(self) -> None:
        if self._current is None:
            return
        scan_index, stamp, T, travel = self._current
        points = voxel_downsample(np.concatenate(self._parts), self._voxel)
        self._done.append(
            Keyframe(len(self._done), scan_index, stamp, T, points.astype(np.float32), travel)
        )
        self._current = None
        self._parts = []

    def finish(self) -> tuple[Keyframe, ...]:
        """All keyframes, the last one closed."""
        self._finish_current()
        return tuple(self._done)
