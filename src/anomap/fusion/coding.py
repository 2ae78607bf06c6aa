"""The multi-sensor colour code of the map (TA-Mapping Sec. 4.3–4.4).

"Standard 24-bit encoding is utilized to represent three separate color channels": red codes
temperature linearly from 0 °C up to the thermal alarm, blue codes the SPL linearly from 0 dB up
to the acoustic alarm, and green marks "common parts, i.e. areas with temperature and sound
level exceeding the set threshold at the same time". Both alarms meet when they fall in one
voxel of ``voxel_size_m`` (0.01 m in the seed): a point is green when its voxel holds a thermal
alarm point and an acoustic alarm point (the seed's KD-tree voxel test, both ways).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.clustering import as_points
from anomap.errors import InputError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_BITS = 21  # voxel indices packed into one int64: 2^21 voxels per axis


def voxel_keys(points: ArrayLike, *, voxel_size_m: float) -> NDArray[np.int64]:
    """(N,) int64: one key per voxel of edge ``voxel_size_m`` (equal keys, same voxel).

    points: (N, 3) float64. Indices are packed into one integer when the cloud spans fewer than
    2^21 voxels per axis (20 km at 1 cm), else numbered through ``np.unique`` on the rows.
    """
    if voxel_size_m <= 0:
        msg = f"voxel size must be > 0 m, got {voxel_size_m}"
        raise InputError(msg)
    p = as_points(points)
    if p.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    if not np.isfinite(p).all():
        msg = "points must be finite to be voxelised; drop NaN positions first (PointCloud.finite)"
        raise InputError(msg)
    ijk = np.floor(p / voxel_size_m).astype(np.int64)
    ijk -= ijk.min(axis=0)
    if int(ijk.max()) < (1 << _BITS):
        keys: NDArray[np.int64] = (ijk[:, 0] << (2 * _BITS)) | (ijk[:, 1] << _BITS) | ijk[:, 2]
        return keys
    _, inverse = np.unique(ijk, axis=0, return_inverse=True)
    return np.asarray(inverse, dtype=np.int64).reshape(-1)


def common_alarm_mask(
    points: ArrayLike,
    thermal_alarm: ArrayLike,
    acoustic_alarm: ArrayLike,
    *,
    voxel_size_m: float,
) -> BoolArray:
    """(N,) bool: the point's voxel holds both a thermal and an acoustic alarm point.

    points: (N, 3); thermal_alarm, acoustic_alarm: (N,) bool.
    """
    keys = voxel_keys(points, voxel_size_m=voxel_size_m)
    th = np.asarray(thermal_alarm, dtype=bool).reshape(-1)
    ac = np.asarray(acoustic_alarm, dtype=bool).reshape(-1)
    if th.shape[0] != keys.shape[0] or ac.shape[0] != keys.shape[0]:
        msg = f"alarm masks have {th.shape[0]} and {ac.shape[0]} values for {keys.shape[0]} points"
        raise InputError(msg)
    both = np.intersect1d(keys[th], keys[ac])
    out: BoolArray = np.isin(keys, both)
    return out


def _ramp(values: FloatArray, top: float) -> NDArray[np.uint8]:
    with np.errstate(invalid="ignore"):
        scaled = np.clip(np.nan_to_num(values, nan=0.0) / max(top, 1e-9), 0.0, 1.0)
    out: NDArray[np.uint8] = np.rint(scaled * 255.0).astype(np.uint8)
    return out


def anomaly_rgb(
    temperature_c: ArrayLike,
    spl_db: ArrayLike,
    *,
    thermal_alarm_c: float,
    acoustic_alarm_db: float,
    thermal_alarm: ArrayLike,
    acoustic_alarm: ArrayLike,
    common: ArrayLike,
    mode: Literal["channels", "exclusive"] = "channels",
) -> NDArray[np.uint8]:
    """(N, 3) uint8 colour code (module docstring).

    ``channels``: R = clip(temperature_c / thermal_alarm_c, 0, 1)·255, B = clip(spl_db /
    acoustic_alarm_db, 0, 1)·255, G = 255 where ``common`` (unseen values count as 0).
    ``exclusive``: (255, 0, 0) thermal alarm only, (0, 0, 255) acoustic alarm only, (0, 255, 0)
    common, black elsewhere.
    temperature_c, spl_db: (N,) fused values; the masks: (N,) bool.
    """
    t = np.asarray(temperature_c, dtype=np.float64).reshape(-1)
    s = np.asarray(spl_db, dtype=np.float64).reshape(-1)
    th = np.asarray(thermal_alarm, dtype=bool).reshape(-1)
    ac = np.asarray(acoustic_alarm, dtype=bool).reshape(-1)
    both = np.asarray(common, dtype=bool).reshape(-1)
    n = t.shape[0]
    if not (s.shape[0] == th.shape[0] == ac.shape[0] == both.shape[0] == n):
        msg = "temperature_c, spl_db and the alarm masks must have one value per point"
        raise InputError(msg)
    rgb = np.zeros((n, 3), dtype=np.uint8)
    if mode == "channels":
        rgb[:, 0] = _ramp(t, thermal_alarm_c)
        rgb[:, 2] = _ramp(s, acoustic_alarm_db)
        rgb[both, 1] = 255
    elif mode == "exclusive":
        rgb[th & ~both, 0] = 255
        rgb[ac & ~both, 2] = 255
        rgb[both, 1] = 255
    else:
        msg = f"unknown colour mode {mode!r}; use 'channels' or 'exclusive'"
        raise InputError(msg)
    return rgb
