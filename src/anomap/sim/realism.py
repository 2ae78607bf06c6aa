"""Driver realism: what real LiDAR/IMU drivers and recorders do that an ideal simulator does not.

The ideal simulator (``DriverRealism(mode="ideal")``, the default) stamps every sweep exactly at
its first firing with Velodyne's ``time`` (or Ouster's ``t``) relative to it, publishes points in
firing order with no missing packet, logs every message a fixed delay after its stamp, and its
IMU shares the LiDAR's clock at a fixed rate with a small residual bias. ``mode="randomised"``
draws, per seed and inspection, a :class:`DriverProfile` from the ranges below (the sources are
on each field) and applies it with the pure kernels :func:`driver_sweep` and
:func:`log_times`:

- the header stamp at the sweep's start (Ouster, Velodyne with ``timestamp_first_packet``) or at
  its end (the Velodyne ROS driver's default: the last packet's time);
- the per-point time field: Velodyne ``time`` float32 s relative to the stamp (negative when
  stamped at the end), Ouster ``t`` uint32 ns, Hesai ``timestamp`` float64 absolute s, Livox
  ``offset_time`` uint32 ns;
- the point order: firing order, ring-major (organised clouds), or ring-major with each ring's
  packets in a scrambled order (drivers that merge per-laser buffers);
- returns lost: extra random drop-outs, organised "no return" rows (NaN), a lost packet (a
  missing azimuth wedge) and an occasional dropped sweep;
- log-time jitter and bursts (a recorder writing several messages late at once);
- the IMU: 100 / 200 / 400 Hz, consumer-grade turn-on bias and noise, and a clock offset of a
  few ms to the LiDAR;
- the platform: a ground robot's gait rolls and pitches its body (the ideal one stays level).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from anomap.core.pointcloud import PointCloud
from anomap.io.recording.encode import PointFieldSpec, PointLayout

FloatArray = NDArray[np.float64]

TimeConvention = Literal["velodyne", "ouster", "hesai", "livox"]
StampAt = Literal["start", "end"]
PointOrder = Literal["firing", "ring_major", "ring_scrambled"]


class DriverRealism(BaseModel):
    """How kind the drivers are (module docstring); ``ideal`` keeps the simulator's output."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    mode: Literal["ideal", "randomised"] = "ideal"
    """``ideal``: the output as before (exact stamps, firing order, no loss, fixed log delays);
    ``randomised``: a DriverProfile drawn per seed and inspection from the ranges below."""
    extra_dropout_max: float = Field(0.05, ge=0, lt=1)
    """Up to this fraction of returns lost at random on top of the model's (dark, specular or
    grazing targets; real VLP-16 indoor clouds miss a few % of the beams)."""
    nan_rows_probability: float = Field(0.3, ge=0, le=1)
    """Chance that the driver publishes an organised cloud: lost returns as NaN rows instead of
    absent (ouster-ros, velodyne ``organize_cloud``)."""
    packet_loss_probability: float = Field(0.05, ge=0, le=1)
    """Per sweep: chance of one lost UDP packet burst (a missing wedge), 1-4 % of the turn (a
    VLP-16 packet is 0.6 % of a 10 Hz turn; bursts of a few packets are common on busy links)."""
    dropped_sweep_probability: float = Field(0.01, ge=0, le=1)
    """Per sweep: chance it never reaches the bag (driver or recorder overload)."""
    log_jitter_ms: float = Field(5.0, ge=0)
    """Mean of the exponential extra log delay of each message (ROS executor and disk)."""
    log_burst_probability: float = Field(0.01, ge=0, le=1)
    """Per message: chance that it starts a burst: it and the next messages are logged up to
    ``log_burst_ms`` late (messages of one topic stay in order)."""
    log_burst_ms: float = Field(150.0, ge=0)
    imu_rates_hz: tuple[float, ...] = (100.0, 200.0, 400.0)
    """IMU output rates drawn from (consumer MEMS drivers: 100-400 Hz)."""
    imu_gyro_bias_deg_s: float = Field(0.5, ge=0)
    """Max turn-on gyro bias per axis, uniform in ±this (ICM-20948 / BMI085 ZRO after
    soldering: ±0.5-5 °/s; drivers that calibrate at start leave a few tenths)."""
    imu_accel_bias_m_s2: float = Field(0.2, ge=0)
    """Max turn-on accel bias per axis (±20 mg: BMI085 / ICM-20948 datasheet zero-g offset)."""
    imu_noise_factor_max: float = Field(3.0, ge=1)
    """Noise densities and bias walks scaled by a factor drawn in [1, this] (mounting
    vibration, consumer parts worse than the datasheet)."""
    imu_clock_offset_ms: float = Field(5.0, ge=0)
    """Max |offset| of the IMU's header stamps to the LiDAR's clock (separate clocks, no PTP)."""
    platform_roll_pitch_deg: tuple[float, float] = (0.5, 2.0)
    """A ground robot's gait roll and pitch amplitudes, each drawn in this range (deg; a
    trotting quadruped rocks ~1-3 deg); used where the config leaves them at 0."""


@dataclass(frozen=True, slots=True)
class DriverProfile:
    """One drawn set of driver behaviours (what a particular robot's drivers do)."""

    stamp_at: StampAt = "start"
    time_field: TimeConvention | None = None
    """None: the sensor's own layout (the ideal output)."""
    point_order: PointOrder = "firing"
    extra_dropout: float = 0.0
    nan_rows: bool = False
    packet_loss_probability: float = 0.0
    dropped_sweep_probability: float = 0.0
    log_jitter_ms: float = 0.0
    log_burst_probability: float = 0.0
    log_burst_ms: float = 0.0
    imu_rate_hz: float | None = None
    imu_gyro_bias_rad_s: tuple[float, float, float] | None = None
    imu_accel_bias_m_s2: tuple[float, float, float] | None = None
    imu_noise_factor: float = 1.0
    imu_clock_offset_ns: int = 0
    platform_roll_deg: float = 0.0
    platform_pitch_deg: float = 0.0

    @property
    def ideal(self) -> bool:
        return self == DriverProfile()


IDEAL = DriverProfile()


def draw_profile(config: DriverRealism, rng: np.random.Generator) -> DriverProfile:
    """A DriverProfile from ``config``'s ranges (``IDEAL`` for mode ``ideal``)."""
    if config.mode == "ideal":
        return IDEAL
    conventions: tuple[TimeConvention, ...] = ("velodyne", "ouster", "hesai", "livox")
    field = conventions[int(rng.integers(len(conventions)))]
    # Ouster and Livox stamp at the start (unsigned offsets); Velodyne and Hesai either way.
    stamp_at: StampAt = "start"
    if field in ("velodyne", "hesai") and rng.random() < 0.5:
        stamp_at = "end"
    orders: tuple[PointOrder, ...] = ("firing", "ring_major", "ring_scrambled")
    order = orders[int(rng.integers(len(orders)))]
    g = math.radians(config.imu_gyro_bias_deg_s)
    gyro = tuple(float(v) for v in rng.uniform(-g, g, 3))
    a = config.imu_accel_bias_m_s2
    accel = tuple(float(v) for v in rng.uniform(-a, a, 3))
    rate = float(config.imu_rates_hz[int(rng.integers(len(config.imu_rates_hz)))])
    offset_ms = float(rng.uniform(-config.imu_clock_offset_ms, config.imu_clock_offset_ms))
    roll, pitch = (float(v) for v in rng.uniform(*config.platform_roll_pitch_deg, 2))
    return DriverProfile(
        stamp_at=stamp_at,
        time_field=field,
        point_order=order,
        extra_dropout=float(rng.uniform(0.0, config.extra_dropout_max)),
        nan_rows=bool(rng.random() < config.nan_rows_probability),
        packet_loss_probability=config.packet_loss_probability,
        dropped_sweep_probability=config.dropped_sweep_probability,
        log_jitter_ms=config.log_jitter_ms,
        log_burst_probability=config.log_burst_probability,
        log_burst_ms=config.log_burst_ms,
        imu_rate_hz=rate,
        imu_gyro_bias_rad_s=(gyro[0], gyro[1], gyro[2]),
        imu_accel_bias_m_s2=(accel[0], accel[1], accel[2]),
        imu_noise_factor=float(rng.uniform(1.0, config.imu_noise_factor_max)),
        imu_clock_offset_ns=round(offset_ms * 1e6),
        platform_roll_deg=roll,
        platform_pitch_deg=pitch,
    )


# --------------------------------------------------------------------------------------------
# the LiDAR driver

#: The per-point time field of each convention: (name, dtype, seconds per unit; None: absolute).
TIME_FIELDS: dict[TimeConvention, tuple[str, str, float | None]] = {
    "velodyne": ("time", "float32", 1.0),
    "ouster": ("t", "uint32", 1e-9),
    "hesai": ("timestamp", "float64", None),
    "livox": ("offset_time", "uint32", 1e-9),
}


def time_layout(convention: TimeConvention) -> PointLayout:
    """The packed PointCloud2 layout x, y, z, intensity float32, ring uint16, then the
    convention's time field (the Velodyne PointXYZIRT shape with another time field)."""
    name, dtype, _ = TIME_FIELDS[convention]
    size = np.dtype(dtype).itemsize
    return PointLayout(
        f"sim_{convention}",
        (
            PointFieldSpec("x", 0, "float32"),
            PointFieldSpec("y", 4, "float32"),
            PointFieldSpec("z", 8, "float32"),
            PointFieldSpec("intensity", 12, "float32"),
            PointFieldSpec("ring", 16, "uint16"),
            PointFieldSpec(name, 18, dtype),  # type: ignore[arg-type]
        ),
        18 + size,
    )


def time_field_values(
    offsets_s: FloatArray, stamp_ns: int, convention: TimeConvention
) -> NDArray[np.generic]:
    """The driver's time field for points ``offsets_s`` (N,) seconds after ``stamp_ns``."""
    _, dtype, unit = TIME_FIELDS[convention]
    if unit is None:
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        return (float(sec) + (nsec * 1e-9 + offsets_s)).astype(np.float64)
    values = offsets_s / unit
    if np.dtype(dtype).kind == "u":
        return np.clip(np.rint(values), 0, np.iinfo(np.uint32).max).astype(np.uint32)
    return values.astype(dtype)


def driver_sweep(
    cloud: PointCloud,
    stamp_ns: int,
    *,
    sweep_ns: int,
    azimuth_span_s: float,
    profile: DriverProfile,
    rng: np.random.Generator,
) -> tuple[int, PointCloud, NDArray[np.int64]] | None:
    """The sweep ``cloud`` (fields ``intensity``, ``ring``, ``time_offset_s`` after
    ``stamp_ns``) as ``profile``'s driver publishes it.

    Returns (header stamp, cloud, index): ``index`` (M,) maps each published point to the input
    point (-1 for a NaN "no return" row); None when the sweep is dropped. The draw order is
    fixed, so the same generator state gives the same sweep. ``sweep_ns``: the sweep's nominal
    duration (the stamp of an end-stamped sweep is its start + this).
    """
    n = len(cloud)
    drop_sweep = rng.random() < profile.dropped_sweep_probability
    loss = rng.random() < profile.packet_loss_probability
    wedge_start = rng.random() * azimuth_span_s
    wedge_len = rng.uniform(0.01, 0.04) * azimuth_span_s
    drop_u = rng.random(n)
    shuffle_key = rng.random(n)
    if drop_sweep:
        return None
    t = np.asarray(cloud.fields["time_offset_s"], dtype=np.float64)
    lost = drop_u < profile.extra_dropout
    if loss:
        lost |= (t >= wedge_start) & (t < wedge_start + wedge_len)
    index = np.arange(n, dtype=np.int64)
    index = np.where(lost, -1, index) if profile.nan_rows else index[~lost]
    ring = np.asarray(cloud.fields["ring"]).astype(np.int64)
    if profile.point_order != "firing" and index.size:
        src = np.maximum(index, 0)
        r = ring[src]
        if profile.point_order == "ring_major":
            key = np.lexsort((t[src], r))
        else:
            # packets of ~1/75 of a turn scrambled within each ring
            packet = np.floor(t[src] / (azimuth_span_s / 75.0))
            key = np.lexsort((t[src], _packet_rank(packet, r, shuffle_key[src]), r))
        index = index[key]
    stamp = stamp_ns + (sweep_ns if profile.stamp_at == "end" else 0)
    valid = index >= 0
    src = np.maximum(index, 0)
    positions = cloud.positions[src].copy()
    positions[~valid] = np.nan
    offsets = t[src] - (stamp - stamp_ns) * 1e-9
    offsets[~valid] = 0.0
    fields: dict[str, NDArray[np.generic]] = {}
    intensity = np.asarray(cloud.fields["intensity"], dtype=np.float32)[src].copy()
    intensity[~valid] = 0.0
    fields["intensity"] = intensity
    fields["ring"] = np.asarray(cloud.fields["ring"], dtype=np.uint16)[src]
    convention = profile.time_field
    if convention is None:
        fields["time_offset_s"] = offsets.astype(np.float32)
    else:
        values = time_field_values(offsets, stamp, convention)
        if TIME_FIELDS[convention][2] is None:
            values = np.where(valid, values, 0.0)
        fields[TIME_FIELDS[convention][0]] = values
    return stamp, PointCloud(positions, fields), index


def _packet_rank(packet: FloatArray, ring: NDArray[np.int64], u: FloatArray) -> FloatArray:
    """A random rank per (ring, packet): each ring's packets in a scrambled order."""
    keys = ring * 1_000_003 + packet.astype(np.int64)
    uniq, inverse = np.unique(keys, return_inverse=True)
    # one uniform per distinct packet: the first point's draw
    first = np.zeros(uniq.size)
    first[inverse[::-1]] = u[::-1]
    out: FloatArray = first[inverse]
    return out


def log_times(
    stamps_ns: NDArray[np.int64],
    delay_ns: int,
    *,
    profile: DriverProfile,
    rng: np.random.Generator,
) -> NDArray[np.int64]:
    """Log times of a topic's messages (stamps (N,) increasing): the fixed delay, plus the
    exponential jitter and bursts of ``profile``, kept increasing (a recorder logs one topic in
    arrival order)."""
    n = stamps_ns.size
    jitter = rng.exponential(max(profile.log_jitter_ms, 1e-9), n) * 1e6
    burst = rng.random(n) < profile.log_burst_probability
    burst_len = rng.uniform(0.0, profile.log_burst_ms, n) * 1e6
    extra = jitter if profile.log_jitter_ms > 0 else np.zeros(n)
    late = np.zeros(n)
    for i in np.flatnonzero(burst).tolist():
        # the burst holds messages back until its end
        end = stamps_ns[i] + delay_ns + burst_len[i]
        late = np.maximum(
            late,
            np.where(
                (stamps_ns >= stamps_ns[i]) & (stamps_ns + delay_ns < end),
                end - (stamps_ns + delay_ns),
                0.0,
            ),
        )
    logs = stamps_ns + delay_ns + np.rint(extra + late).astype(np.int64)
    step = np.arange(n, dtype=np.int64)
    out: NDArray[np.int64] = np.maximum.accumulate(logs - step) + step
    return out
