"""The dense inspection map: every sweep, deskewed at the refined trajectory, voxel-averaged.

Charron et al. (Sec. 3.1) generate their inspection map decoupled from SLAM, from the refined
high-rate trajectory; SLAM maps "are inherently sparse" (Sec. 2). Here each sweep is read again,
every point moved with the sensor pose at its own time (interpolated on the refined
trajectory), range- and crop-filtered, and averaged into voxels: a map point is the mean of the
returns in its voxel, with

- ``scan_count``: how many sweeps hit the voxel (uint16),
- ``intensity``: the mean return intensity, when the scans have one (float32),
- ``normals``: Open3D's PCA normals, turned towards the mean sensor position that saw the voxel.

Memory is bounded by the map, not the recording: each sweep is reduced to its voxels at once;
every few sweeps they are summed together and added to the map's sorted voxels in place, the
voxels the map does not have yet inserted in key order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from anomap.core.pointcloud import PointCloud
from anomap.core.trajectory import Trajectory, interpolate_poses
from anomap.mapping.config import MapConfig

FloatArray = NDArray[np.float64]

_KEY_BITS = 21
_KEY_OFFSET = 1 << (_KEY_BITS - 1)
_KEY_MASK = (1 << _KEY_BITS) - 1
#: Sweeps reduced on their own, then merged into the map together (one sort for all).
_MERGE_EVERY = 32


# --------------------------------------------------------------------------------------------
# kernels


def voxel_keys(points: FloatArray, voxel_m: float) -> NDArray[np.int64]:
    """One int64 key per point (N,) of ``points: (N, 3)``: 21 bits per axis (±10 km at 1 cm)."""
    idx = np.floor(points / voxel_m).astype(np.int64) + _KEY_OFFSET
    idx = np.clip(idx, 0, _KEY_MASK)
    out: NDArray[np.int64] = (idx[:, 0] << (2 * _KEY_BITS)) | (idx[:, 1] << _KEY_BITS) | idx[:, 2]
    return out


def deskew_points(
    points: FloatArray,
    times_ns: NDArray[np.int64],
    trajectory: Trajectory,
    *,
    bin_ns: int,
    max_gap_ns: int | None = None,
    extrapolate_ns: int = 0,
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """Points ``(N, 3)`` of a sweep in the sensor frame, moved to the trajectory's frame with the
    pose at each point's time ``times_ns: (N,)`` (binned to ``bin_ns``).

    trajectory: sensor poses ``T_world_sensor``. Returns world points (N, 3), ok (N,) where the
    trajectory covers the time, and the mean sensor position (3,) over the sweep.
    """
    if times_ns.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=bool), np.full(3, np.nan)
    # bins relative to the sweep's first point: small integers, counted instead of sorted
    t0 = int(times_ns.min())
    bins = (times_ns - t0) // bin_ns
    present = np.bincount(bins) > 0
    unique = np.flatnonzero(present)
    inverse = (np.cumsum(present) - 1)[bins]
    T, ok_bins = interpolate_poses(
        trajectory,
        t0 + unique * bin_ns + bin_ns // 2,
        max_gap_ns=max_gap_ns,
        extrapolate_ns=extrapolate_ns,
    )
    ok = ok_bins[inverse]
    R = T[inverse, :3, :3]
    t = T[inverse, :3, 3]
    world = np.einsum("nij,nj->ni", R, points) + t
    origin = T[ok_bins, :3, 3].mean(axis=0) if bool(ok_bins.any()) else np.full(3, np.nan)
    return world, ok, origin


def range_mask(points: FloatArray, *, min_m: float, max_m: float | None) -> NDArray[np.bool_]:
    """Points ``(N, 3)`` of a sweep (sensor frame) within [min_m, max_m] of the sensor."""
    r = np.linalg.norm(points, axis=1)
    keep = np.isfinite(r) & (r >= min_m)
    if max_m is not None:
        keep &= r <= max_m
    result: NDArray[np.bool_] = keep
    return result


def crop_mask(
    points: FloatArray, lower: tuple[float, float, float], upper: tuple[float, float, float]
) -> NDArray[np.bool_]:
    """Points ``(N, 3)`` inside the axis-aligned box [lower, upper]."""
    lo = np.asarray(lower)
    hi = np.asarray(upper)
    out: NDArray[np.bool_] = np.all((points >= lo) & (points <= hi), axis=1)
    return out


def estimate_normals(
    points: FloatArray, viewpoints: FloatArray, *, radius_m: float, max_nn: int
) -> NDArray[np.float32]:
    """Unit normals (N, 3) of ``points: (N, 3)`` (Open3D PCA over a hybrid radius/kNN
    neighbourhood), each turned towards its ``viewpoints: (N, 3)``."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius_m, max_nn=max_nn))
    normals = np.asarray(cloud.normals, dtype=np.float64)
    flip = np.einsum("ij,ij->i", normals, viewpoints - points) < 0
    normals[flip] *= -1.0
    return normals.astype(np.float32)


# --------------------------------------------------------------------------------------------
# accumulation


@dataclass(frozen=True, slots=True)
class _Chunk:
    keys: NDArray[np.int64]
    sums: FloatArray  # (M, 8): x y z intensity vx vy vz points
    scans: NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class VoxelPart:
    """Voxel sums of some sweeps (:meth:`VoxelMap.part`): keys (M,) sorted and unique, sums
    (M, 8) x y z intensity vx vy vz points, scans (M,) sweeps per voxel."""

    keys: NDArray[np.int64]
    sums: FloatArray
    scans: NDArray[np.int64]
    has_intensity: bool = False
    sweeps: int = 0


def _reduce(chunks: list[_Chunk]) -> _Chunk:
    """Chunks summed per key into one, keys sorted and unique.

    Each chunk's keys are sorted already, so a stable sort (timsort for int64) of their
    concatenation only merges runs: near-linear for two chunks, O(n log k) for k.
    """
    if len(chunks) == 1:
        return chunks[0]
    keys = np.concatenate([c.keys for c in chunks])
    sums = np.concatenate([c.sums for c in chunks])
    scans = np.concatenate([c.scans for c in chunks])
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    first = np.ones(sorted_keys.shape[0], dtype=bool)
    first[1:] = sorted_keys[1:] != sorted_keys[:-1]
    # each entry's output row, in input order: bincount then reads the sums sequentially
    # (2x faster than gathering the (M, 8) sums into key order for reduceat)
    group = np.empty(sorted_keys.shape[0], dtype=np.int64)
    group[order] = np.cumsum(first) - 1
    m = int(np.count_nonzero(first))
    merged = np.zeros((m, sums.shape[1]))
    for k in range(sums.shape[1]):
        merged[:, k] = np.bincount(group, weights=sums[:, k], minlength=m)
    counts = np.bincount(group, weights=scans, minlength=m).astype(np.int64)
    return _Chunk(sorted_keys[first], merged, counts)


class VoxelMap:
    """Voxel averages of points added sweep by sweep (see the module doc)."""

    def __init__(self, voxel_m: float) -> None:
        self.voxel_m = voxel_m
        # sorted runs of voxels, each at most half the size of the one before (a log-structured
        # merge: a voxel is copied O(log runs) times, not once per merge as by inserting into one
        # growing array)
        self._runs: list[_Chunk] = []
        self._pending: list[_Chunk] = []
        self.has_intensity = False
        self.sweeps = 0

    def add(
        self, points: FloatArray, origin: FloatArray, intensity: FloatArray | None = None
    ) -> None:
        """Add one sweep: world points (N, 3), the sensor position (3,), intensities (N,)."""
        if points.shape[0] == 0:
            return
        # the sweep reduced to its voxels (one scan each) ...
        keys = voxel_keys(points, self.voxel_m)
        unique, inverse = np.unique(keys, return_inverse=True)
        m = unique.shape[0]
        sums = np.zeros((m, 8))
        for k in range(3):
            sums[:, k] = np.bincount(inverse, weights=points[:, k], minlength=m)
        counts = np.bincount(inverse, minlength=m).astype(np.float64)
        if intensity is not None:
            self.has_intensity = True
            sums[:, 3] = np.bincount(inverse, weights=intensity, minlength=m)
        sums[:, 4:7] = origin[None, :] * counts[:, None]
        sums[:, 7] = counts
        self._pending.append(_Chunk(unique, sums, np.ones(m, dtype=np.int64)))
        self.sweeps += 1
        if len(self._pending) >= _MERGE_EVERY:
            self._merge()

    def _merge(self) -> None:
        if self._pending:
            # the pending sweeps summed per voxel, one run more ...
            self._runs.append(_reduce(self._pending))
            self._pending = []
        # ... merged with the runs before it while they are not much larger
        while len(self._runs) >= 2 and len(self._runs[-2].keys) <= 2 * len(self._runs[-1].keys):
            last = self._runs.pop()
            self._runs[-1] = _reduce([self._runs[-1], last])

    def _map(self) -> _Chunk | None:
        """All the sweeps so far in one run."""
        self._merge()
        if len(self._runs) > 1:
            self._runs = [_reduce(self._runs)]
        return self._runs[0] if self._runs else None

    def part(self) -> VoxelPart:
        """The sweeps added so far, in one run: what a worker that mapped some of the sweeps
        sends back to be merged (:meth:`merge`)."""
        chunk = self._map()
        if chunk is None:
            empty = np.zeros(0, dtype=np.int64)
            return VoxelPart(empty, np.zeros((0, 8)), empty.copy())
        return VoxelPart(chunk.keys, chunk.sums, chunk.scans, self.has_intensity, self.sweeps)

    def merge(self, part: VoxelPart) -> None:
        """Add the voxels of sweeps mapped elsewhere (another :class:`VoxelMap` of the same
        voxel size, :meth:`part`): the map is the one all the sweeps would have made here."""
        if part.keys.shape[0]:
            self._merge()
            # the part as one more run, the largest first (as the runs' merge expects)
            self._runs.append(_Chunk(part.keys, part.sums, part.scans))
            self._runs.sort(key=lambda c: -len(c.keys))
        self.has_intensity |= part.has_intensity
        self.sweeps += part.sweeps

    def __len__(self) -> int:
        chunk = self._map()
        return 0 if chunk is None else int(chunk.keys.shape[0])

    def to_cloud(self, config: MapConfig) -> PointCloud:
        """The map: voxels seen by ``min_scans_per_voxel`` sweeps, cropped, with normals.

        positions: (N, 3) float64, map frame; fields ``scan_count`` (N,) uint16, ``intensity``
        (N,) float32 when the sweeps had one, ``normals`` (N, 3) float32.
        """
        chunk = self._map()
        if chunk is None:
            return PointCloud(np.zeros((0, 3)), {})
        keep = chunk.scans >= config.min_scans_per_voxel
        sums = chunk.sums[keep]
        scans = chunk.scans[keep]
        n = sums[:, 7:8]
        positions = sums[:, :3] / n
        viewpoints = sums[:, 4:7] / n
        if config.crop_min_m is not None and config.crop_max_m is not None:
            inside = crop_mask(positions, config.crop_min_m, config.crop_max_m)
            positions, viewpoints, sums, scans, n = (
                positions[inside],
                viewpoints[inside],
                sums[inside],
                scans[inside],
                n[inside],
            )
        fields: dict[str, NDArray[np.generic]] = {
            "scan_count": np.minimum(scans, np.iinfo(np.uint16).max).astype(np.uint16)
        }
        if self.has_intensity:
            fields["intensity"] = (sums[:, 3] / n[:, 0]).astype(np.float32)
        if positions.shape[0] >= 3:
            fields["normals"] = estimate_normals(
                positions,
                viewpoints,
                radius_m=config.normal_radius_factor * config.voxel_size_m,
                max_nn=config.normal_max_nn,
            )
        else:
            fields["normals"] = np.zeros((positions.shape[0], 3), dtype=np.float32)
        return PointCloud(positions, fields)
