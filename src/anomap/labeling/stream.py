"""A camera stream onto the map: every image at the camera's pose, fused per point.

    fused = label_stream(recording, resolution, trajectory, map_points, sensor="thermal")
    fused.scalar.max          # (N,) °C, the hottest view of each point (TA-Mapping Sec. 5.4)

For each image of the sensor's topic (streamed, one at a time): the camera pose is the
trajectory interpolated at the image stamp (linear + SLERP) composed with the sensor's
extrinsics, ``T_map_cam = T_map_base(t) @ T_base_cam``; the image becomes values (°C, dB, RGB;
``values.py``), optionally a detector's mask; the projection says which points each pixel labels,
occlusion-correct (``project.py``); the accumulators fuse it (``fusion.py``). Frames outside the
trajectory are skipped and counted (one warning at the end); a keyframe option skips frames
until the camera has moved or turned enough (Charron et al. Sec. 3.2.1). Every frame is checked
first (``anomap.io.frame_check``): one of another size or encoding, or with NaN/inf pixels, is
dropped and counted per reason (one warning at the end), and a topic whose frames are mostly bad
stops the run (``LabelingConfig.max_dropped_fraction``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.recording import Recording
from anomap.core.records import ImageRecord
from anomap.core.trajectory import Trajectory, interpolate_poses
from anomap.core.transforms import invert_T, rotation_angle_deg
from anomap.errors import CalibrationError, DataQualityWarning, InputError
from anomap.io.frame_check import DroppedFrames, FrameSpec, frame_problem
from anomap.labeling.config import LabelingConfig
from anomap.labeling.fusion import (
    ClassAccumulator,
    ClassField,
    ColorAccumulator,
    ColorField,
    ScalarAccumulator,
    ScalarField,
)
from anomap.labeling.project import Projection, project_image_to_points, sample_image
from anomap.labeling.values import LABEL_KINDS, image_values
from anomap.rig.model import UNITS_BY_KIND
from anomap.rig.resolution import RigResolution, SensorResolution

#: ``(frames done, frames in the topic or None)``.
LabelingProgress = Callable[[int, int | None], None]
#: A detector: an image -> (H, W) integer class or instance ids of its pixels, or None when
#: it has nothing to say about this image (no imported mask for it).
Detector = Callable[[ImageRecord], NDArray[np.integer[Any]] | None]

#: What the scalar of each kind is called on the map.
SCALAR_NAMES = {"thermal": "temperature_c", "acoustic": "spl_db"}

_NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class FusedField:
    """What one camera stream put on the map.

    sensor, kind: the rig sensor and its kind. n_points: the map's size.
    frame_stamps_ns: (F,) int64 sensor stamps of the frames used; a field's ``*_frame`` index
        points into it.
    scalar: temperature_c (thermal) or spl_db (acoustic); color: rgb cameras; classes: the
        detector's masks, when one was given. Each is None where it does not apply.
    frames_read / frames_used / frames_outside_trajectory / frames_skipped_keyframe /
    frames_skipped_motion: what happened to the topic's images.
    dropped: the frames left out as unusable (another size or encoding, NaN/inf pixels), per
        reason.
    """

    sensor: str
    kind: str
    n_points: int
    frame_stamps_ns: NDArray[np.int64]
    scalar: ScalarField | None
    color: ColorField | None
    classes: ClassField | None
    frames_read: int
    frames_used: int
    frames_outside_trajectory: int
    frames_skipped_keyframe: int
    frames_skipped_motion: int
    dropped: DroppedFrames = field(default_factory=DroppedFrames)

    def point_fields(self) -> dict[str, NDArray[np.generic]]:
        """Per-point fields for a map file (map.ply), named with their units.

        ``<scalar>_max``, ``<scalar>_mean``, ``<scalar>_count``; ``rgb``; ``class_id``,
        ``class_probability``, ``class_views``.
        """
        out: dict[str, NDArray[np.generic]] = {}
        if self.scalar is not None:
            name = self.scalar.name
            out[f"{name}_max"] = self.scalar.max.astype(np.float32)
            out[f"{name}_mean"] = self.scalar.mean.astype(np.float32)
            out[f"{name}_count"] = self.scalar.count
        if self.color is not None:
            out["rgb"] = self.color.rgb
        if self.classes is not None:
            out["class_id"] = self.classes.label.astype(np.int32)
            out["class_probability"] = self.classes.probability
            out["class_views"] = self.classes.seen
        return out


def label_stream(
    recording: Recording,
    resolution: RigResolution,
    trajectory: Trajectory,
    points_map: ArrayLike,
    *,
    sensor: str,
    config: LabelingConfig | None = None,
    units: str | None = None,
    detector: Detector | None = None,
    normals_map: ArrayLike | None = None,
    time_offset_ns: int = 0,
    progress: LabelingProgress | None = None,
) -> FusedField:
    """Label the map with every image of ``sensor`` (see the module docstring).

    recording: open recording; only the sensor's topic is read, one message at a time.
    resolution: the rig resolved against it (camera model and ``T_base_sensor`` of the sensor).
    trajectory: ``T_map_base`` (the base frame of the rig) at increasing stamps.
    points_map: (N, 3) float64 map points, map frame.
    sensor: the rig's name of a thermal, acoustic or rgb camera.
    units: the rig's units of a thermal sensor (None: centikelvin, the rig's default).
    detector: image -> (H, W) integer mask; its ids are fused into ``classes``.
    normals_map: (N, 3) map normals, to pick each point's least oblique RGB view.
    time_offset_ns: added to every image stamp (the rig's ``time_offset_s``).
    progress: called with (frames done, frames in the topic) after each image.
    Raises InputError / CalibrationError for a sensor that cannot be labelled from.
    """
    cfg = config or LabelingConfig()
    pts = np.asarray(points_map, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        msg = f"points_map must be (N, 3) in the map frame, got shape {pts.shape}"
        raise InputError(msg)
    sres = _sensor(resolution, sensor)
    camera, T_base_cam = _calibration(sres)
    base = resolution.base_frame.lstrip("/")
    if trajectory.child_frame.lstrip("/") != base:
        msg = (
            f"the trajectory is of {trajectory.child_frame!r}, but the rig's base frame is "
            f"{base!r}; pass the trajectory of the rig's base (T_map_base)"
        )
        raise CalibrationError(msg)
    if cfg.check_map_spacing:
        _warn_sparse_map(pts, cfg.projection.hit_radius_m)
    n = pts.shape[0]
    scalar = (
        ScalarAccumulator(n, name=SCALAR_NAMES[sres.kind]) if sres.kind in SCALAR_NAMES else None
    )
    color = ColorAccumulator(n, normals_map=normals_map) if sres.kind == "rgb" else None
    fc = cfg.fusion
    classes = (
        ClassAccumulator(
            n,
            fusion=fc.mask_fusion,
            detector_precision=fc.detector_precision,
            background_id=fc.background_id,
            class_ids=fc.class_ids,
            max_classes=fc.max_classes,
        )
        if detector is not None
        else None
    )
    info = recording.topics().get(sres.topic)
    total = info.count if info is not None else None
    max_gap = None if cfg.max_pose_gap_s is None else round(cfg.max_pose_gap_s * _NS)
    kf = cfg.keyframes
    pc = cfg.projection
    # units None: the kind's default, as image_values reads it (rgb: the first image's encoding)
    spec_units = units if units is not None else UNITS_BY_KIND.get(sres.kind, (None,))[0]
    spec = FrameSpec.of(sres.kind, units=spec_units, camera=camera, encoding=sres.encoding)
    dropped = DroppedFrames()
    stamps: list[int] = []
    read = outside = skipped_kf = skipped_motion = 0
    last_T: NDArray[np.float64] | None = None
    for message in recording.messages([sres.topic]):
        record = message.record
        if not isinstance(record, ImageRecord):
            continue
        read += 1
        dropped.seen(sres.topic)
        problem = frame_problem(record, spec)
        if problem is not None:
            dropped.drop(sres.topic, problem)
            # a topic that is mostly bad stops as soon as that is certain
            dropped.check(sres.topic, cfg.max_dropped_fraction, total=total)
            _report(progress, read, total)
            continue
        stamp = int(record.stamp_ns) + int(time_offset_ns)
        T, ok = interpolate_poses(trajectory, np.array([stamp]), max_gap_ns=max_gap)
        if not ok[0]:
            outside += 1
            _report(progress, read, total)
            continue
        T_map_cam = T[0] @ T_base_cam
        # the motion and keyframe filters (Charron et al. Sec. 3.2.1)
        if (
            kf.max_rotation_rate_deg_s is not None
            and _turn_rate_deg_s(trajectory, stamp, kf.rate_window_s, max_gap)
            > kf.max_rotation_rate_deg_s
        ):
            skipped_motion += 1
            _report(progress, read, total)
            continue
        if (
            kf.enabled
            and last_T is not None
            and not _moved(last_T, T_map_cam, kf.min_translation_m, kf.min_rotation_deg)
        ):
            skipped_kf += 1
            _report(progress, read, total)
            continue
        values = image_values(record, kind=sres.kind, units=units)
        projection = project_image_to_points(
            pts,
            camera,
            invert_T(T_map_cam),
            hit_radius_m=pc.hit_radius_m,
            depth_tolerance_m=pc.depth_tolerance_m,
            min_range_m=pc.min_range_m,
            max_range_m=pc.max_range_m,
            mode=pc.mode,
        )
        frame = len(stamps)
        stamps.append(stamp)
        last_T = T_map_cam
        sampled = sample_image(projection, values)
        if scalar is not None:
            scalar.update(projection, sampled, frame)
        if color is not None:
            color.update(projection, sampled, frame, points_map=pts)
        if classes is not None and detector is not None:
            mask = detector(record)
            # None: this image has no mask (imported masks cover some frames), which is no
            # evidence either way; an all-background mask would be negative evidence
            if mask is not None:
                classes.update(projection, _mask_values(mask, projection, sensor), frame)
        _report(progress, read, total)
    if outside:
        msg = (
            f"{outside} of {read} images of {sensor!r} ({sres.topic}) are outside the "
            "trajectory (before its start, after its end or in a gap) and were skipped"
        )
        warnings.warn(msg, DataQualityWarning, stacklevel=2)
    dropped.check(sres.topic, cfg.max_dropped_fraction)
    dropped.warn(sres.topic, sensor)
    return FusedField(
        sensor=sensor,
        kind=sres.kind,
        n_points=n,
        frame_stamps_ns=np.asarray(stamps, dtype=np.int64),
        scalar=None if scalar is None else scalar.result(),
        color=None if color is None else color.result(),
        classes=None if classes is None else classes.result(),
        frames_read=read,
        frames_used=len(stamps),
        frames_outside_trajectory=outside,
        frames_skipped_keyframe=skipped_kf,
        frames_skipped_motion=skipped_motion,
        dropped=dropped,
    )


def _report(progress: LabelingProgress | None, done: int, total: int | None) -> None:
    if progress is not None:
        progress(done, total)


def _sensor(resolution: RigResolution, name: str) -> SensorResolution:
    names = [s.name for s in resolution.sensors]
    if name not in names:
        msg = f"the rig has no sensor {name!r}; its sensors: {', '.join(names)}"
        raise InputError(msg)
    sres = resolution.sensor(name)
    if sres.kind not in LABEL_KINDS:
        msg = (
            f"sensor {name!r} is a {sres.kind} sensor; the map is labelled from "
            f"{', '.join(LABEL_KINDS)} cameras"
        )
        raise InputError(msg)
    if not sres.found:
        msg = f"sensor {name!r}: topic {sres.topic} is not in the recording; check the rig"
        raise InputError(msg)
    return sres


def _calibration(sres: SensorResolution) -> tuple[Any, NDArray[np.float64]]:
    if sres.camera is None:
        msg = (
            f"sensor {sres.name!r} has no camera model (no CameraInfo, no intrinsics in the "
            "rig); add intrinsics or intrinsics_file to the rig"
        )
        raise CalibrationError(msg)
    if sres.T_base_sensor is None:
        msg = (
            f"sensor {sres.name!r} has no extrinsics (no /tf_static path to the base frame); "
            "add extrinsics to the rig"
        )
        raise CalibrationError(msg)
    return sres.camera, np.asarray(sres.T_base_sensor, dtype=np.float64)


def _moved(
    T_a: NDArray[np.float64],
    T_b: NDArray[np.float64],
    min_translation_m: float,
    min_rotation_deg: float,
) -> bool:
    """Whether the camera moved or turned enough between two poses (either threshold)."""
    if float(np.linalg.norm(T_b[:3, 3] - T_a[:3, 3])) >= min_translation_m:
        return True
    angle = rotation_angle_deg(T_a[:3, :3].T @ T_b[:3, :3])
    return float(angle) >= min_rotation_deg


def _turn_rate_deg_s(
    trajectory: Trajectory, stamp_ns: int, window_s: float, max_gap_ns: int | None
) -> float:
    """Angular rate of the base at ``stamp_ns`` over ``window_s`` (deg/s; 0 at the ends)."""
    half = round(0.5 * window_s * _NS)
    T, ok = interpolate_poses(
        trajectory, np.array([stamp_ns - half, stamp_ns + half]), max_gap_ns=max_gap_ns
    )
    if not ok.all():
        return 0.0
    return float(rotation_angle_deg(T[0, :3, :3].T @ T[1, :3, :3])) / window_s


def _mask_values(mask: ArrayLike, projection: Projection, sensor: str) -> NDArray[np.generic]:
    m = np.asarray(mask)
    if m.shape != (projection.height, projection.width):
        msg = (
            f"the detector gave a {m.shape} mask for {sensor!r} images of "
            f"{projection.height} x {projection.width}; it must return one id per pixel"
        )
        raise InputError(msg)
    return sample_image(projection, m)


def _warn_sparse_map(points_map: NDArray[np.float64], hit_radius_m: float) -> None:
    """Warn when rays would slip between map points: median spacing above the hit radius.

    (A map sampled with 1.4 cm median spacing leaks with R = 1 cm: 14 % of the labels belong to
    surfaces behind the one the camera sees; with R = 2 cm, 0.5 %; tests/labeling.)
    """
    from scipy.spatial import cKDTree

    finite = points_map[np.all(np.isfinite(points_map), axis=1)]
    if finite.shape[0] < 10:
        return
    rng = np.random.default_rng(0)
    sample = finite[rng.choice(finite.shape[0], size=min(2000, finite.shape[0]), replace=False)]
    dist, _ = cKDTree(finite).query(sample, k=2)
    spacing = float(np.median(dist[:, 1]))
    if spacing > hit_radius_m:
        suggest = math.ceil(spacing * 1000) / 1000  # the spacing, rounded up to the mm
        msg = (
            f"the map's median point spacing is {spacing:.3f} m, more than the hit radius "
            f"({hit_radius_m} m): pixel rays can pass between the points of a near surface and "
            f"label what lies behind it; set labeling hit_radius_m to >= {suggest}"
        )
        warnings.warn(msg, DataQualityWarning, stacklevel=3)
