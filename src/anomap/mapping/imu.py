"""The IMU as the odometry uses it: rotation between two instants, and the direction of gravity.

TA-Mapping (Sec. 4.2) aligns consecutive scans "using the IMU data" (the quaternion of the LiDAR's
built-in IMU) before ICP; here the IMU's rotation between two sweeps is the initial guess and the
deskewing rotation of KISS-ICP. The rotation comes from the orientation quaternions when the IMU
sends them (relative rotation of two SLERPed samples), else from the integrated angular rate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.records import ImuRecord

FloatArray = NDArray[np.float64]

#: A gap between IMU samples wider than this is a dropout: no rotation is integrated across it.
MAX_IMU_GAP_NS = 50_000_000

_INITIAL_CAPACITY = 1024


@dataclass(frozen=True, slots=True)
class ImuSeries:
    """IMU samples in arrays.

    stamps_ns: (N,) int64 increasing; gyro_rad_s, accel_m_s2: (N, 3) float64 in the IMU frame;
    orientation_xyzw: (N, 4) float64 or None when the IMU sends no orientation.
    """

    stamps_ns: NDArray[np.int64]
    gyro_rad_s: FloatArray
    accel_m_s2: FloatArray
    orientation_xyzw: FloatArray | None


class ImuBuffer:
    """IMU samples as they stream in, kept in growing arrays; out-of-order samples are dropped."""

    def __init__(self) -> None:
        self._n = 0
        self._stamps = np.zeros(_INITIAL_CAPACITY, dtype=np.int64)
        self._data = np.zeros((_INITIAL_CAPACITY, 10))
        self._has_orientation = True
        self.dropped = 0

    def __len__(self) -> int:
        return self._n

    @property
    def last_stamp_ns(self) -> int | None:
        return int(self._stamps[self._n - 1]) if self._n else None

    def add(self, record: ImuRecord) -> None:
        """Append one sample (dropped, and counted, when not after the last one)."""
        if self._n and record.stamp_ns <= self._stamps[self._n - 1]:
            self.dropped += 1
            return
        if self._n == self._stamps.shape[0]:
            self._stamps = np.concatenate([self._stamps, np.zeros_like(self._stamps)])
            self._data = np.concatenate([self._data, np.zeros_like(self._data)])
        q = record.orientation_xyzw
        if q is None:
            self._has_orientation = False
            q = np.array([0.0, 0.0, 0.0, 1.0])
        self._stamps[self._n] = record.stamp_ns
        self._data[self._n, :3] = record.angular_velocity_rad_s
        self._data[self._n, 3:6] = record.linear_acceleration_m_s2
        self._data[self._n, 6:] = q
        self._n += 1

    def covers(self, stamp_ns: int) -> bool:
        """Whether samples up to ``stamp_ns`` have arrived."""
        return self._n > 0 and int(self._stamps[self._n - 1]) >= stamp_ns

    def series(self) -> ImuSeries:
        n = self._n
        return ImuSeries(
            self._stamps[:n],
            self._data[:n, :3],
            self._data[:n, 3:6],
            self._data[:n, 6:] if self._has_orientation else None,
        )

    def drop_before(self, stamp_ns: int) -> None:
        """Forget samples older than ``stamp_ns`` (keeping one before it for interpolation)."""
        keep_from = max(int(np.searchsorted(self._stamps[: self._n], stamp_ns)) - 1, 0)
        if keep_from < 4096:
            return
        n = self._n - keep_from
        self._stamps[:n] = self._stamps[keep_from : self._n]
        self._data[:n] = self._data[keep_from : self._n]
        self._n = n


def relative_rotation(
    imu: ImuSeries,
    t0_ns: int,
    t1_ns: int,
    *,
    mode: Literal["orientation", "gyro"] = "gyro",
    max_gap_ns: int = MAX_IMU_GAP_NS,
    gyro_bias_rad_s: FloatArray | None = None,
) -> FloatArray | None:
    """Rotation ``R_imu(t0)_imu(t1)`` of the IMU frame from ``t0_ns`` to ``t1_ns`` (3, 3).

    mode: ``orientation`` composes the SLERPed orientations at t0 and t1,
        ``R = R_w_imu(t0)^T R_w_imu(t1)``; ``gyro`` integrates the angular rate (midpoint rule,
        the rate linearly interpolated between samples), less ``gyro_bias_rad_s`` (3,) when
        given (the odometry's running estimate of the turn-on bias).
    Returns None when the samples do not cover [t0, t1] or have a gap wider than ``max_gap_ns``
    inside it (the caller then falls back to its motion model).
    """
    st = imu.stamps_ns
    if st.size < 2 or t0_ns < st[0] or t1_ns > st[-1] or t1_ns < t0_ns:
        return None
    i0 = max(int(np.searchsorted(st, t0_ns, side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(st, t1_ns, side="left")), st.size - 1)
    if i1 > i0 and int(np.max(np.diff(st[i0 : i1 + 1]))) > max_gap_ns:
        return None
    if t1_ns == t0_ns:
        return np.eye(3)
    if mode == "orientation":
        from scipy.spatial.transform import Rotation, Slerp

        if imu.orientation_xyzw is None:
            return None
        window = slice(i0, i1 + 1)
        t = (st[window] - st[i0]).astype(np.float64)
        slerp = Slerp(t, Rotation.from_quat(imu.orientation_xyzw[window]))
        R = slerp([float(t0_ns - st[i0]), float(t1_ns - st[i0])])
        out: FloatArray = (R[0].inv() * R[1]).as_matrix()
        return out
    inner = st[(st > t0_ns) & (st < t1_ns)]
    grid = np.concatenate([[t0_ns], inner, [t1_ns]]).astype(np.int64)
    mid = 0.5 * (grid[1:] + grid[:-1])
    ts = st.astype(np.float64)
    w = np.stack([np.interp(mid, ts, imu.gyro_rad_s[:, k]) for k in range(3)], axis=1)
    if gyro_bias_rad_s is not None:
        w = w - np.asarray(gyro_bias_rad_s, dtype=np.float64)[None, :]
    steps = rotvec_to_R(w * (np.diff(grid) * 1e-9)[:, None])
    out = np.eye(3)
    for step in steps:
        out = out @ step
    return out


def rotvec_to_R(rotvec: FloatArray) -> FloatArray:
    """Rotation matrices (N, 3, 3) of rotation vectors (N, 3), Rodrigues' formula."""
    theta = np.linalg.norm(rotvec, axis=1)
    small = theta < 1e-12
    axis = rotvec / np.where(small, 1.0, theta)[:, None]
    K = np.zeros((rotvec.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2] = -axis[:, 2], axis[:, 1]
    K[:, 1, 0], K[:, 1, 2] = axis[:, 2], -axis[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -axis[:, 1], axis[:, 0]
    s = np.sin(theta)[:, None, None]
    c = (1.0 - np.cos(theta))[:, None, None]
    out: FloatArray = np.eye(3)[None] + s * K + c * (K @ K)
    return out


def gravity_levelling(
    imu: ImuSeries, t0_ns: int, *, window_ns: int = 1_000_000_000
) -> FloatArray | None:
    """Rotation ``R_level_imu`` (3, 3) that brings the IMU frame at ``t0_ns`` to a frame with z up
    and the same heading, or None without samples near ``t0_ns``.

    From the orientation quaternion when the IMU sends one (REP 145: it is relative to a z-up
    world), else from the mean specific force over ``window_ns`` from t0 (which points up when
    the accelerations average out, as they do for a walking or driving robot).
    """
    from scipy.spatial.transform import Rotation

    st = imu.stamps_ns
    sel = (st >= t0_ns - window_ns // 10) & (st <= t0_ns + window_ns)
    if not bool(sel.any()):
        return None
    if imu.orientation_xyzw is not None:
        q = imu.orientation_xyzw[int(np.flatnonzero(sel)[0])]
        R_w_imu = Rotation.from_quat(q).as_matrix()
        up_imu = R_w_imu.T @ np.array([0.0, 0.0, 1.0])
    else:
        f = imu.accel_m_s2[sel].mean(axis=0)
        norm = float(np.linalg.norm(f))
        if not np.isfinite(norm) or norm < 1.0:
            return None
        up_imu = f / norm
    return rotation_between(up_imu, np.array([0.0, 0.0, 1.0]))


def specific_force_sum(imu: ImuSeries, t0_ns: int, t1_ns: int) -> tuple[FloatArray, int]:
    """Sum (3,) of the specific forces sampled in (t0_ns, t1_ns], and how many there were."""
    sel = (imu.stamps_ns > t0_ns) & (imu.stamps_ns <= t1_ns)
    return imu.accel_m_s2[sel].sum(axis=0), int(sel.sum())


def up_from_trajectory_forces(force_sum_odom: FloatArray) -> FloatArray | None:
    """The up direction (3,) in the odometry frame from the summed specific forces rotated into
    it. Over a whole run the accelerations integrate to the change of velocity, which is ~0
    for a robot that starts and ends at rest, so the sum points up (``f = R^T (a - g)``)."""
    norm = float(np.linalg.norm(force_sum_odom))
    if not np.isfinite(norm) or norm == 0.0:
        return None
    out: FloatArray = force_sum_odom / norm
    return out


def rotation_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """The smallest rotation R (3, 3) with ``R @ a ∥ b`` for unit vectors ``a``, ``b`` (3,)."""
    from scipy.spatial.transform import Rotation

    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    c = float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # opposite: half a turn about any axis perpendicular to a
        perp = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        R180: FloatArray = Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp)).as_matrix()
        return R180
    R: FloatArray = Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_matrix()
    return R
