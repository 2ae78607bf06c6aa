"""Which images of a long recording to label: keyframes by motion, blurred frames left out.

    keep = select_keyframes(stamps_ns, T_map_cam, min_translation_m=1.0, min_rotation_deg=30.0,
                            max_rotation_rate_deg_s=5.0)

Charron et al. Sec. 3.2.1 (image and pose extraction): "uses the trajectory to extract images given
a user-specified minimum rotation or translation in between each consecutively selected image.
Furthermore, the trajectory can be used to filter out images that may have high distortion by
calculating the rotation rates." The rule, as in their software (beam_robotics
``inspection::ImageExtractor``, ``beam::PassedMotionThreshold``):

1. a frame turning faster than ``max_rotation_rate_deg_s`` is never selected (motion blur);
2. the first frame that passes 1 is selected;
3. after it, a frame is selected when the camera has moved at least ``min_translation_m`` *or*
   turned at least ``min_rotation_deg`` since the last selected frame (and passes 1).

The rotation rate of frame i is the larger of the rates over the intervals to its neighbours,
``angle(R_{i-1}^T R_i) / dt`` and ``angle(R_i^T R_{i+1}) / dt``: the exposure lies around the
stamp, on either side. Distances and relative rotations do not change under a rigid motion of
the whole trajectory, so neither does the selection.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.trajectory import Trajectory, interpolate_poses
from anomap.core.transforms import rotation_angle_deg
from anomap.errors import InputError
from anomap.labeling.config import KeyframeConfig

#: Distances within this of a threshold count as reaching it (a straight line sampled at
#: 0.1 m steps reaches 1 m after exactly 10 steps, not 11, despite rounding).
_EPS_M = 1e-9
_EPS_DEG = 1e-9


#: The seed's authors' example thresholds (beam_robotics ``inspection/config/Examples/
#: ImageExtractorConfigExample.json``: ``distance_between_images_m`` 1,
#: ``rotation_between_images_deg`` 30, ``max_rotation_rate_deg_per_s`` 5); the seed itself
#: leaves them to the user. 5 deg/s over a 10 ms exposure blurs 1.5 px at the centre of a 2048 px
#: image with a 60 degree field of view. (The streaming labeling's own defaults, 0.25 m and 10
#: degrees, are in :class:`~anomap.labeling.config.KeyframeConfig`.)
AUTHORS_EXAMPLE = KeyframeConfig(
    enabled=True, min_translation_m=1.0, min_rotation_deg=30.0, max_rotation_rate_deg_s=5.0
)


def rotation_rates_deg_s(stamps_ns: ArrayLike, T_map_cam: ArrayLike) -> NDArray[np.float64]:
    """(F,) rotation rate of each frame in deg/s: the larger of the rates to its neighbours.

    stamps_ns: (F,) strictly increasing int64 stamps. T_map_cam: (F, 4, 4) camera poses.
    A single frame has rate 0.
    """
    t, T = _check(stamps_ns, T_map_cam)
    f = t.shape[0]
    rates = np.zeros(f, dtype=np.float64)
    if f < 2:
        return rates
    R = T[:, :3, :3]
    step_deg = np.asarray(rotation_angle_deg(np.swapaxes(R[:-1], 1, 2) @ R[1:]), dtype=np.float64)
    dt_s = np.diff(t).astype(np.float64) * 1e-9
    interval = step_deg / dt_s
    rates[:-1] = interval
    rates[1:] = np.maximum(rates[1:], interval)
    return rates


def select_keyframes(
    stamps_ns: ArrayLike,
    T_map_cam: ArrayLike,
    *,
    min_translation_m: float | None = 1.0,
    min_rotation_deg: float | None = 30.0,
    max_rotation_rate_deg_s: float | None = 5.0,
) -> NDArray[np.int64]:
    """Indices of the frames to label (the module's rule), increasing.

    stamps_ns: (F,) strictly increasing int64 sensor stamps of the images.
    T_map_cam: (F, 4, 4) float64 camera poses at those stamps (map frame; any fixed frame).
    min_translation_m, min_rotation_deg, max_rotation_rate_deg_s: :class:`KeyframeConfig`.
    Returns (K,) int64 indices; empty when no frame passes the rate limit.
    Raises InputError for mismatched shapes, unsorted stamps or non-positive thresholds.
    """
    for name, v in (
        ("min_translation_m", min_translation_m),
        ("min_rotation_deg", min_rotation_deg),
        ("max_rotation_rate_deg_s", max_rotation_rate_deg_s),
    ):
        if v is not None and not v > 0:
            msg = f"{name} must be > 0 or None, got {v}"
            raise InputError(msg)
    t, T = _check(stamps_ns, T_map_cam)
    if t.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    ok = np.ones(t.shape[0], dtype=bool)
    if max_rotation_rate_deg_s is not None:
        ok = rotation_rates_deg_s(t, T) <= max_rotation_rate_deg_s
    candidates = np.flatnonzero(ok)
    if candidates.size == 0:
        return np.zeros(0, dtype=np.int64)
    if min_translation_m is None and min_rotation_deg is None:
        return candidates.astype(np.int64)
    # sequential by nature (each choice moves the reference), but O(F) with cheap steps
    pos = T[:, :3, 3]
    R = T[:, :3, :3]
    keep = [int(candidates[0])]
    ref_p, ref_R = pos[keep[0]], R[keep[0]]
    for i in candidates[1:]:
        moved = (
            min_translation_m is not None
            and float(np.linalg.norm(pos[i] - ref_p)) >= min_translation_m - _EPS_M
        )
        if not moved and min_rotation_deg is not None:
            turned = float(rotation_angle_deg(ref_R.T @ R[i]))
            moved = turned >= min_rotation_deg - _EPS_DEG
        if moved:
            keep.append(int(i))
            ref_p, ref_R = pos[i], R[i]
    return np.asarray(keep, dtype=np.int64)


def select_keyframes_config(
    stamps_ns: ArrayLike, T_map_cam: ArrayLike, config: KeyframeConfig | None = None
) -> NDArray[np.int64]:
    """:func:`select_keyframes` with the thresholds of a :class:`KeyframeConfig`."""
    cfg = config or AUTHORS_EXAMPLE
    return select_keyframes(
        stamps_ns,
        T_map_cam,
        min_translation_m=cfg.min_translation_m,
        min_rotation_deg=cfg.min_rotation_deg,
        max_rotation_rate_deg_s=cfg.max_rotation_rate_deg_s,
    )


def keyframe_stamps(
    image_stamps_ns: ArrayLike,
    trajectory: Trajectory,
    T_base_cam: ArrayLike,
    config: KeyframeConfig | None = None,
    *,
    max_gap_ns: int | None = None,
) -> NDArray[np.int64]:
    """The stamps of the images to label, from a camera's image stamps and the trajectory.

    image_stamps_ns: (F,) stamps of the camera's images (any order, duplicates allowed).
    trajectory: ``T_map_base``; T_base_cam: (4, 4) the camera's extrinsics, so that
    ``T_map_cam = T_map_base(t) @ T_base_cam`` (linear + SLERP between poses).
    max_gap_ns: images inside a trajectory gap longer than this get no pose and are left out
    (as are images before its start or after its end).
    Returns (K,) int64 stamps, increasing.
    """
    stamps = np.unique(np.asarray(image_stamps_ns, dtype=np.int64))
    T_map_base, ok = interpolate_poses(trajectory, stamps, max_gap_ns=max_gap_ns)
    T_bc = np.asarray(T_base_cam, dtype=np.float64)
    if T_bc.shape != (4, 4):
        msg = f"T_base_cam must be (4, 4), got {T_bc.shape}"
        raise InputError(msg)
    stamps, T_map_cam = stamps[ok], T_map_base[ok] @ T_bc
    keep = select_keyframes_config(stamps, T_map_cam, config)
    out: NDArray[np.int64] = stamps[keep]
    return out


def _check(
    stamps_ns: ArrayLike, T_map_cam: ArrayLike
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    t = np.asarray(stamps_ns)
    if t.ndim != 1 or (t.size and t.dtype.kind not in "iu"):
        msg = f"stamps_ns must be (F,) integer nanoseconds, got {t.dtype} with shape {t.shape}"
        raise InputError(msg)
    T = np.asarray(T_map_cam, dtype=np.float64)
    if T.shape != (t.shape[0], 4, 4):
        msg = f"T_map_cam must be ({t.shape[0]}, 4, 4) for {t.shape[0]} stamps, got {T.shape}"
        raise InputError(msg)
    t = t.astype(np.int64)
    if t.size > 1 and np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        msg = (
            f"stamps_ns must increase strictly: frame {i + 1} ({int(t[i + 1])}) is not after "
            f"frame {i} ({int(t[i])}); sort the frames and drop duplicates"
        )
        raise InputError(msg)
    if not np.all(np.isfinite(T)):
        msg = "T_map_cam holds NaN or inf; drop the frames without a pose"
        raise InputError(msg)
    return t, T
