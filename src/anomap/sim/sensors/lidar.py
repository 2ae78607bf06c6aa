"""Spinning LiDAR: one sweep of a multi-beam sensor, cast firing by firing into the scene.

Each laser firing is cast from the sensor pose at its own firing time, and its point is
given, as the Velodyne and Ouster ROS drivers give it, in the sensor frame *at that firing
time* (range × beam direction: the driver knows nothing of the motion), in one cloud stamped
with the sweep start and each point's ``time_offset_s`` after it. That is the motion
distortion of a real sweep: read as if all in the frame at the stamp, a moving sensor's
points are smeared; a deskewing stage maps each with the pose at ``t0 + time_offset_s``,
``p_map = T_map_sensor(t0 + time_offset_s) @ p``, onto the surfaces.

Sensor frame: x forward (azimuth 0), y left, z up (REP 103); the head spins clockwise seen
from above (both vendors), so the azimuth decreases with time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.pointcloud import PointCloud
from anomap.errors import InputError
from anomap.sim import _vec, surface
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import Scene
from anomap.sim.sensors._common import truncated_normal

FloatArray = NDArray[np.float64]
PoseFunction = Callable[[FloatArray], FloatArray]


@dataclass(frozen=True, slots=True)
class LidarModel:
    """A spinning multi-beam LiDAR.

    elevations_deg: (L,) elevation of each laser, in firing order within a block.
    rings: (L,) the ``ring`` field of each laser (the driver's beam index).
    laser_offsets_s: (L,) firing time of each laser after its block starts.
    azimuth_offsets_deg: (L,) horizontal offset of each beam from the block's azimuth.
    block_period_s, blocks_per_sweep: a sweep is ``blocks_per_sweep`` firing blocks
        ``block_period_s`` apart, starting at the stamp; ``rotation_hz`` the spin rate.
    range_min_m, range_max_m: no return nearer / beyond; ``range_max_m`` is reached on a
        target of reflectivity ``range_max_reflectivity`` at normal incidence, and the
        reachable range of a target scales as ``sqrt(ρ cos θ / range_max_reflectivity)``
        (the 1/r² link budget of a diffuse target).
    range_sigma_m: 1σ range noise along the ray, drawn from a Gaussian truncated at
        ``noise_clip_sigma`` σ.
    return_probability: chance of a return from a target in reach (random drop-outs).
    intensity_scale: intensity of a ρ = 1 target at normal incidence within
        ``intensity_range_ref_m``; ``intensity = scale · ρ · cos θ ·
        min(1, (range_ref / r)^intensity_falloff_exponent) · (1 + intensity_noise_rel · n)``.
    """

    name: str
    elevations_deg: tuple[float, ...]
    rings: tuple[int, ...]
    laser_offsets_s: tuple[float, ...]
    azimuth_offsets_deg: tuple[float, ...]
    block_period_s: float
    blocks_per_sweep: int
    rotation_hz: float
    range_min_m: float
    range_max_m: float
    range_max_reflectivity: float
    range_sigma_m: float
    noise_clip_sigma: float = 3.0
    return_probability: float = 0.998
    intensity_scale: float = 100.0
    intensity_range_ref_m: float = 1.0
    intensity_falloff_exponent: float = 0.0
    intensity_noise_rel: float = 0.05
    pattern: Literal["spinning", "rosette"] = "spinning"
    rosette_fov_deg: float = 70.4
    rosette_prism_hz: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        n = len(self.elevations_deg)
        lengths = {len(self.rings), len(self.laser_offsets_s), len(self.azimuth_offsets_deg)}
        if n == 0 or lengths != {n}:
            msg = f"lidar {self.name!r}: per-laser tuples must all have {n} > 0 entries"
            raise InputError(msg)
        if self.blocks_per_sweep <= 0 or self.block_period_s <= 0 or self.rotation_hz <= 0:
            msg = f"lidar {self.name!r}: blocks, block period and rotation rate must be > 0"
            raise InputError(msg)
        if not 0 <= self.range_min_m < self.range_max_m:
            msg = f"lidar {self.name!r}: need 0 <= range_min_m < range_max_m"
            raise InputError(msg)

    @property
    def n_lasers(self) -> int:
        return len(self.elevations_deg)

    @property
    def sweep_duration_s(self) -> float:
        return self.blocks_per_sweep * self.block_period_s

    def firing_pattern(
        self, t0_s: float = 0.0
    ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.uint16]]:
        """Per point of a full sweep, block-major: time after the stamp (s), azimuth (rad),
        elevation (rad) and ring. Each (blocks · lasers,). ``t0_s``: the sweep's start, which
        only a non-repetitive (``rosette``) pattern depends on."""
        block = np.arange(self.blocks_per_sweep, dtype=np.float64)
        t = block[:, None] * self.block_period_s + np.asarray(self.laser_offsets_s)[None, :]
        t = t.reshape(-1)
        if self.pattern == "rosette":
            return self._rosette(t, t0_s)
        # The azimuth of each laser at its own firing time (the VLP-16 manual interpolates the
        # azimuth the same way), clockwise: decreasing.
        az = -2.0 * math.pi * self.rotation_hz * t
        az = az + np.tile(np.radians(np.asarray(self.azimuth_offsets_deg)), self.blocks_per_sweep)
        el = np.tile(np.radians(np.asarray(self.elevations_deg)), self.blocks_per_sweep)
        ring = np.tile(np.asarray(self.rings, dtype=np.uint16), self.blocks_per_sweep)
        return t, az, el, ring

    def _rosette(
        self, t: FloatArray, t0_s: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.uint16]]:
        # Two Risley prisms turning in opposite senses deflect the beam by the sum of two
        # rotating vectors of half the field's radius each: a rosette around the optical axis
        # (x) that never repeats when the rates' ratio is irrational (Livox Mid-70 manual).
        # The phase runs on the absolute time, so each sweep fills other gaps.
        half = 0.25 * math.radians(self.rosette_fov_deg)
        tau = t0_s + t
        w1, w2 = (2.0 * math.pi * f for f in self.rosette_prism_hz)
        u = half * (np.cos(w1 * tau) + np.cos(w2 * tau))
        v = half * (np.sin(w1 * tau) + np.sin(w2 * tau))
        off = np.hypot(u, v)  # off-axis angle
        phi = np.arctan2(v, u)
        x = np.cos(off)
        y = np.sin(off) * np.cos(phi)
        z = np.sin(off) * np.sin(phi)
        az = np.arctan2(y, x)
        el = np.arcsin(np.clip(z, -1.0, 1.0))
        ring = np.tile(np.asarray(self.rings, dtype=np.uint16), self.blocks_per_sweep)
        return t, az, el, ring


# Velodyne VLP-16 User Manual (63-9243 Rev. E), Sec. 9 "Firing Timing": 16 lasers fired
# 2.304 µs apart in a 55.296 µs firing sequence; laser ids 0..15 at elevations -15, 1, -13, 3,
# ..., 15 (Table 9-1); ring = rank of elevation (velodyne_pointcloud). Datasheet (63-9229):
# 30° vertical FOV, 2° spacing, 100 m range, ±3 cm typical accuracy, read here as a 2σ bound:
# σ = 1.5 cm. 10 Hz: 0.1 s / 55.296 µs = 1808 sequences (0.199° azimuth steps). Intensity is
# the manual's calibrated reflectivity (0–100 for diffuse targets, range-compensated by the
# sensor: no falloff). Minimum range 0.9 m: the ROS velodyne_pointcloud driver's default.
_VLP16_EL = (
    -15.0,
    1.0,
    -13.0,
    3.0,
    -11.0,
    5.0,
    -9.0,
    7.0,
    -7.0,
    9.0,
    -5.0,
    11.0,
    -3.0,
    13.0,
    -1.0,
    15.0,
)
VLP16 = LidarModel(
    name="Velodyne VLP-16",
    elevations_deg=_VLP16_EL,
    rings=tuple(int(r) for r in np.argsort(np.argsort(_VLP16_EL))),
    laser_offsets_s=tuple(2.304e-6 * i for i in range(16)),
    azimuth_offsets_deg=(0.0,) * 16,
    block_period_s=55.296e-6,
    blocks_per_sweep=1808,
    rotation_hz=10.0,
    range_min_m=0.9,
    range_max_m=100.0,
    range_max_reflectivity=0.8,
    range_sigma_m=0.015,
    intensity_scale=100.0,
    intensity_falloff_exponent=0.0,
)

# Ouster OS1-32 (OS1 Rev 6 datasheet; Software User Manual): 32 beams uniformly over 45°
# (+22.5° .. -22.5°; ring 0 = the top beam, as ouster-ros numbers them), all beams of a
# column fired together, 1024 columns at 10 Hz (97.66 µs per column); 120 m at > 80 %
# reflectivity; precision 1–3 cm → σ = 1.5 cm; minimum range 0.5 m. The ``intensity``
# channel is the signal photon count, falling off with range (1/r² beyond ~2 m here).
# Beam azimuth offsets (±~3° per beam in the sensor's metadata) are left at 0.
_OS1_EL = tuple(22.5 - 45.0 * i / 31.0 for i in range(32))
OS1_32 = LidarModel(
    name="Ouster OS1-32",
    elevations_deg=_OS1_EL,
    rings=tuple(range(32)),
    laser_offsets_s=(0.0,) * 32,
    azimuth_offsets_deg=(0.0,) * 32,
    block_period_s=0.1 / 1024,
    blocks_per_sweep=1024,
    rotation_hz=10.0,
    range_min_m=0.5,
    range_max_m=120.0,
    range_max_reflectivity=0.8,
    range_sigma_m=0.015,
    intensity_scale=3000.0,
    intensity_range_ref_m=2.0,
    intensity_falloff_exponent=2.0,
)


# Livox Mid-70 (user manual v1.2): non-repetitive rosette, 70.4° circular field of view,
# 100 000 points/s, 90 m at 10 % reflectivity (260 m at 80 %: 90 m at 0.1 is the limit here),
# range precision 2 cm (1σ), minimum 0.05 m (blind zone; 1 m is the driver's usable default);
# frames of 0.1 s (10 Hz). The prism rates are chosen with an irrational ratio (the manual gives
# none); intensity is the reflectivity 0-255 (ρ · 255, no falloff). One beam: ring 0. The
# driver's point time is ``offset_time`` uint32 ns after the frame's stamp.
LIVOX_MID70 = LidarModel(
    name="Livox Mid-70",
    elevations_deg=(0.0,),
    rings=(0,),
    laser_offsets_s=(0.0,),
    azimuth_offsets_deg=(0.0,),
    block_period_s=1e-5,
    blocks_per_sweep=10_000,
    rotation_hz=10.0,
    range_min_m=1.0,
    range_max_m=90.0,
    range_max_reflectivity=0.1,
    range_sigma_m=0.02,
    intensity_scale=255.0,
    intensity_falloff_exponent=0.0,
    pattern="rosette",
    rosette_fov_deg=70.4,
    rosette_prism_hz=(126.6, -81.3 * math.sqrt(2.0) / 1.4),
)


@dataclass(frozen=True, slots=True)
class LidarSweep:
    """One sweep as the driver publishes it, plus its truth.

    t0_s: the stamp (sweep start), in the time base of ``T_map_sensor_at``.
    cloud: returns, each in the sensor frame at its firing time (module docstring), stamped
        ``t0_s``: positions (N, 3) float64, fields
        ``intensity`` (N,) float32, ``ring`` (N,) uint16, ``time_offset_s`` (N,) float32
        (firing time − t0_s).
    instance_id: (N,) int32 object hit by each return (truth, not written into bags).
    range_true_m: (N,) noise-free range along the ray (truth).
    point_true_map: (N, 3) noise-free hit point, map frame (truth).
    T_map_sensor_t0: (4, 4) the sensor pose at the stamp.
    """

    t0_s: float
    cloud: PointCloud
    instance_id: NDArray[np.int32]
    range_true_m: FloatArray
    point_true_map: FloatArray
    T_map_sensor_t0: FloatArray

    def __len__(self) -> int:
        return len(self.cloud)


def _poses(T_map_sensor_at: PoseFunction, times_s: FloatArray) -> FloatArray:
    T = np.asarray(T_map_sensor_at(times_s), dtype=np.float64)
    if T.shape != (times_s.size, 4, 4):
        msg = f"T_map_sensor_at must return ({times_s.size}, 4, 4) poses, got {T.shape}"
        raise InputError(msg)
    return T


def render_sweep(
    raycaster: SceneRaycaster,
    scene: Scene,
    model: LidarModel,
    T_map_sensor_at: PoseFunction,
    t0_s: float,
    rng: np.random.Generator,
) -> LidarSweep:
    """One sweep of ``model`` starting at ``t0_s``.

    raycaster: the scene's geometry; scene: its surface properties (reflectivity) — the same
        objects (a scene differing only in temperatures or patches may reuse the raycaster).
    T_map_sensor_at: ``times_s (M,) -> (M, 4, 4)`` sensor poses; called once with every
        distinct firing time (sorted) and once with ``[t0_s]``. Use seconds from the start of
        the recording, not since the epoch: float64 resolves ~0.2 µs at 1.7e9 s, coarser than
        the VLP-16's 2.3 µs laser spacing.
    rng: all randomness (range noise, drop-outs, intensity noise): the same generator state
        gives bit-identical sweeps.
    """
    t_rel, az, el, ring = model.firing_pattern(t0_s)
    n = t_rel.size
    # One pose per distinct firing time (VLP-16: every laser; OS1: every column).
    times_s = t0_s + t_rel
    block_times, inverse = np.unique(times_s, return_inverse=True)
    T_blocks = _poses(T_map_sensor_at, block_times)
    T_t0 = _poses(T_map_sensor_at, np.array([t0_s]))[0]
    ce = np.cos(el)
    dirs_s = np.stack([ce * np.cos(az), ce * np.sin(az), np.sin(el)], axis=1)
    R = T_blocks[inverse, :3, :3]
    origins = T_blocks[inverse, :3, 3]
    dirs_map = np.einsum("nij,nj->ni", R, dirs_s)
    hits = raycaster.cast(origins, dirs_map)

    # Random draws for every ray, in a fixed order, so the stream never depends on the scene.
    noise = truncated_normal(rng, n, model.noise_clip_sigma)
    drop_u = rng.random(n)
    inten_noise = rng.standard_normal(n)

    rho = np.nan_to_num(surface.lidar_reflectivity(scene, hits.instance_id), nan=0.0)
    cos_inc = np.abs(_vec.dot_rows(hits.normal, dirs_map))
    r = hits.range_m
    reach = model.range_max_m * np.sqrt(
        np.clip(rho * cos_inc / model.range_max_reflectivity, 0.0, 1.0)
    )
    keep = hits.hit & (r >= model.range_min_m) & (r <= reach)
    keep &= drop_u < model.return_probability
    idx = np.flatnonzero(keep)

    r_true = r[idx]
    r_meas = r_true + model.range_sigma_m * noise[idx]
    # The driver knows nothing of the motion: each point is the noisy range along its beam in
    # the sensor frame at its own firing time, and the whole sweep carries the start stamp.
    positions = dirs_s[idx] * r_meas[:, None]
    with np.errstate(divide="ignore"):
        falloff = np.minimum(
            1.0, (model.intensity_range_ref_m / r_true) ** model.intensity_falloff_exponent
        )
    intensity = model.intensity_scale * rho[idx] * cos_inc[idx] * falloff
    intensity = np.maximum(intensity * (1.0 + model.intensity_noise_rel * inten_noise[idx]), 0.0)
    cloud = PointCloud(
        positions,
        {
            "intensity": intensity.astype(np.float32),
            "ring": ring[idx],
            "time_offset_s": t_rel[idx].astype(np.float32),
        },
    )
    return LidarSweep(
        t0_s=float(t0_s),
        cloud=cloud,
        instance_id=hits.instance_id[idx],
        range_true_m=r_true,
        point_true_map=hits.point[idx],
        T_map_sensor_t0=T_t0,
    )
