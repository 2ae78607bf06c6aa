"""Captures: what the sensor hub records at one stop (STF-Inspector Sec. 2.1-2.2, Table 1).

A :class:`Capture` is one synchronised set: the depth image (the frame every other image is
aligned to here), the thermal image resampled onto it, optionally the colour image, the hub's
pose, the ambient temperature and humidity, and optionally an instance mask on the depth frame.
The seed aligns depth and thermal to the colour frame (Sec. 2.2.1, Eq. 1-3); the object point
clouds and thermal values it compares are the same either way, and the depth frame is 7x
smaller than the colour one, so anomap aligns to depth (the colour image stays available for a
colour segmenter).

:func:`load_captures` reads an anomap recording with its rig (any format
``anomap.io.recording.open_recording`` reads) and returns one capture per depth image, which for
a stop-and-capture recording is one per stop. ``masks="truth"`` imports the instance masks
beside the recording (``truth/masks/depth/<stamp>.png``, as the simulator writes them,
docs/simulator.md), read by :func:`anomap.io.masks.read_instance_id_png`. A capture without any
pose (a fixed station or a handheld hub: no odometry, no /tf) is taken in its own frame when
the captures are registered to the baselines (``global_alignment="fpfh_ransac_icp"``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from anomap.change.config import CaptureConfig
from anomap.core.camera import CameraModel
from anomap.core.records import ImageRecord, ScalarRecord, TransformRecord
from anomap.core.trajectory import interpolate_poses
from anomap.errors import CalibrationError, InputError, MappingError
from anomap.io.masks import read_instance_id_png
from anomap.io.recording import open_recording
from anomap.labeling.values import image_values, rgb_colors
from anomap.mapping.recorded_poses import recorded_trajectory
from anomap.mapping.rgbd_odometry import depth_to_meters
from anomap.rig.model import load_rig
from anomap.rig.resolution import resolve_rig

if TYPE_CHECKING:
    from anomap.rig.model import Rig

FloatArray = NDArray[np.float64]
MaskSource = Literal["none", "truth"]


@dataclass(frozen=True, slots=True)
class Capture:
    """One stop of the sensor hub.

    stamp_ns: the depth image's sensor stamp.
    depth_m: (H, W) float32 z-depth in metres, NaN where there is no return.
    depth_camera: the depth camera's model (H x W); rays_z1: (H*W, 3) float64 pixel rays with
        z = 1 in its optical frame (``p = rays_z1 * depth``).
    T_map_cam: (4, 4) float64 pose of the depth camera (``p_map = T_map_cam @ p_cam``).
    thermal_c: (H, W) float32 °C of the thermal image sampled at each depth pixel's 3D point
        (nearest thermal pixel; pixels without a return at their nearest return's depth), NaN
        where the thermal camera does not see it.
    temperature_c, humidity: ambient air at the capture (°C, relative humidity 0-1); NaN when
        the rig has no such sensor.
    instance_mask: (H, W) int32 instance ids on the depth frame (0: none), or None.
    instance_labels: class name of each instance id, when known.
    rgb: (Hc, Wc, 3) uint8 colour image, its camera and pose, when loaded.
    """

    stamp_ns: int
    depth_m: NDArray[np.float32]
    depth_camera: CameraModel
    rays_z1: FloatArray
    T_map_cam: FloatArray
    thermal_c: NDArray[np.float32]
    temperature_c: float
    humidity: float
    instance_mask: NDArray[np.int32] | None = None
    instance_labels: dict[int, str] = field(default_factory=dict)
    rgb: NDArray[np.uint8] | None = None
    rgb_camera: CameraModel | None = None
    T_map_rgb: FloatArray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.depth_m.shape[0]), int(self.depth_m.shape[1]))

    def points_cam(self, stride: int = 1) -> tuple[FloatArray, NDArray[np.intp]]:
        """Valid depth pixels (every ``stride``-th row and column) as points (N, 3) in the
        camera frame, and their flat pixel index."""
        h, w = self.shape
        if stride > 1:
            grid = np.arange(0, h, stride)[:, None] * w + np.arange(0, w, stride)[None, :]
            grid = grid.reshape(-1)
            idx = grid[np.isfinite(self.depth_m.reshape(-1)[grid])]
        else:
            idx = np.flatnonzero(np.isfinite(self.depth_m.reshape(-1)))
        d = self.depth_m.reshape(-1)[idx].astype(np.float64)
        return self.rays_z1[idx] * d[:, None], idx

    def with_mask(
        self, mask: NDArray[np.integer[Any]], labels: dict[int, str] | None = None
    ) -> Capture:
        """The same capture with another instance mask (H, W) on the depth frame."""
        m = np.asarray(mask)
        if m.shape != self.shape:
            msg = (
                f"an instance mask of shape {m.shape} does not fit the {self.shape} depth "
                "frame; resample it onto the depth camera first"
            )
            raise InputError(msg)
        return Capture(
            stamp_ns=self.stamp_ns,
            depth_m=self.depth_m,
            depth_camera=self.depth_camera,
            rays_z1=self.rays_z1,
            T_map_cam=self.T_map_cam,
            thermal_c=self.thermal_c,
            temperature_c=self.temperature_c,
            humidity=self.humidity,
            instance_mask=m.astype(np.int32, copy=False),
            instance_labels=dict(labels or {}),
            rgb=self.rgb,
            rgb_camera=self.rgb_camera,
            T_map_rgb=self.T_map_rgb,
        )


# --- kernels -------------------------------------------------------------------------------------


_RAYS_CACHE: dict[str, FloatArray] = {}


def pixel_rays_z1(camera: CameraModel) -> FloatArray:
    """Rays (H*W, 3) with z = 1 through every pixel centre of ``camera`` (row-major).

    Cached per camera model (its repr: type, size, intrinsics, distortion): a recording's depth
    camera is the same in every frame and every inspection of a rig. Do not modify the result.
    """
    key = repr(camera)
    hit = _RAYS_CACHE.get(key)
    if hit is not None:
        return hit
    if len(_RAYS_CACHE) > 8:
        _RAYS_CACHE.clear()
    u, v = np.meshgrid(
        np.arange(camera.width, dtype=np.float64), np.arange(camera.height, dtype=np.float64)
    )
    rays, ok = camera.unproject(np.stack([u.reshape(-1), v.reshape(-1)], axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        out: FloatArray = rays / rays[:, 2:3]
    out[~ok | (rays[:, 2] <= 0)] = np.nan
    out.setflags(write=False)
    _RAYS_CACHE[key] = out
    return out


def sample_onto_depth(
    depth_m: NDArray[np.float32],
    rays_z1: FloatArray,
    image: NDArray[np.generic],
    camera: CameraModel,
    T_cam_depth: FloatArray,
    *,
    stride: int = 2,
) -> NDArray[np.float32]:
    """Values of another camera's single-channel ``image`` at each depth pixel (nearest pixel).

    depth_m: (H, W) metres (NaN: no return); rays_z1: (H*W, 3); image: (h, w) of ``camera``;
    T_cam_depth: (4, 4) from the depth camera to the other camera. Returns (H, W) float32, NaN
    where the other camera does not see the pixel's point (pixels without a return use the
    nearest return's depth). No occlusion
    test: the cameras of a hub are centimetres apart (STF-Inspector Eq. 1 treats them as a stereo
    pair with a small baseline). stride: only every stride-th pixel (both axes) is projected,
    its value copied to the stride x stride block it starts, where all have a return: a
    thermal pixel spans several depth pixels (Lepton 160 px over 57°, L515 640 px over 70°).
    """
    from scipy import ndimage

    h, w = depth_m.shape
    sub = np.asarray(depth_m[::stride, ::stride], dtype=np.float64)
    sh, sw = sub.shape
    grid = (np.arange(sh)[:, None] * stride * w + np.arange(sw)[None, :] * stride).reshape(-1)
    valid = np.isfinite(sub)
    vals = np.full(sh * sw, np.nan, dtype=np.float32)
    if valid.any():
        # pixels without a return take their nearest return's depth: with a hub baseline of a
        # few centimetres the parallax (seed Eq. 1, L / z) hardly depends on z, and dark or
        # grazing surfaces (few L515 returns) keep their thermal values
        near = ndimage.distance_transform_edt(~valid, return_distances=False, return_indices=True)
        filled = sub[near[0], near[1]].reshape(-1)
        # (R r) z + t: rotate the rays once, then scale by depth
        R = np.ascontiguousarray(T_cam_depth[:3, :3].T)
        pts = (rays_z1[grid] @ R) * filled[:, None] + T_cam_depth[:3, 3]
        uv, ok = camera.project(pts)
        ok &= np.isfinite(filled)
        ui = np.clip((uv[ok, 0] + 0.5).astype(np.intp), 0, camera.width - 1)
        vi = np.clip((uv[ok, 1] + 0.5).astype(np.intp), 0, camera.height - 1)
        vals[np.flatnonzero(ok)] = np.asarray(image, dtype=np.float32)[vi, ui]
    block = np.repeat(np.repeat(vals.reshape(sh, sw), stride, axis=0), stride, axis=1)
    out: NDArray[np.float32] = block[:h, :w].copy()
    return out


# --- loading -------------------------------------------------------------------------------------


def resolve_inspection(path: Path | str) -> tuple[Path, Path, Path | None]:
    """(recording, rig.yaml, truth folder or None) of an inspection folder (the output of
    ``anomap sim`` for one inspection: ``recording``, ``rig.yaml``, ``truth/``)."""
    p = Path(path)
    if not p.exists():
        msg = f"{p} does not exist; give an inspection folder (recording + rig.yaml)"
        raise InputError(msg)
    candidates = [p / "recording", p / "recording.bag", p / "recording.mcap"]
    recording = next((c for c in candidates if c.exists()), None)
    rig = p / "rig.yaml"
    if recording is None or not rig.is_file():
        msg = (
            f"{p} is not an inspection folder: it needs a recording (recording, recording.bag) "
            "and rig.yaml beside it, as `anomap sim plenum --out DIR` writes"
        )
        raise InputError(msg)
    truth = p / "truth"
    return recording, rig, truth if truth.is_dir() else None


def _sensor_of_kind(resolution: Any, kind: str, *, required: bool) -> Any:
    found = [s for s in resolution.sensors if s.kind == kind and s.found]
    if not found:
        if required:
            msg = (
                f"the rig has no {kind} sensor with data in the recording; change detection "
                "needs one"
            )
            raise InputError(msg)
        return None
    return found[0]


def _calibrated(sres: Any) -> tuple[CameraModel, FloatArray]:
    if sres.camera is None or sres.T_base_sensor is None:
        msg = (
            f"sensor {sres.name!r} has no camera model or extrinsics (CameraInfo, /tf_static or "
            "the rig); add intrinsics and extrinsics to the rig"
        )
        raise CalibrationError(msg)
    return sres.camera, np.asarray(sres.T_base_sensor, dtype=np.float64)


def _nearest(stamps: NDArray[np.int64], stamp: int, max_gap_ns: int) -> int | None:
    if stamps.size == 0:
        return None
    i = int(np.argmin(np.abs(stamps - stamp)))
    return i if abs(int(stamps[i]) - stamp) <= max_gap_ns else None


def _ambient(records: list[tuple[int, float]], stamp: int, window_ns: int) -> float:
    if not records:
        return float("nan")
    stamps = np.array([s for s, _ in records], dtype=np.int64)
    values = np.array([v for _, v in records], dtype=np.float64)
    near = np.abs(stamps - stamp) <= window_ns
    if not near.any():
        near = np.abs(stamps - stamp) == np.min(np.abs(stamps - stamp))
    return float(values[near].mean())


def load_captures(
    inspection: Path | str,
    *,
    config: CaptureConfig | None = None,
    masks: MaskSource = "none",
    global_alignment: str = "icp_from_poses",
) -> list[Capture]:
    """The captures of one inspection folder (recording + rig.yaml [+ truth/]), in time order.

    One capture per depth image; the thermal (and colour) image of the same stop is the one
    nearest in time within ``config.capture_gap_s``. Poses: the rig's odometry topic (or
    /tf), interpolated at each image's stamp, composed with the sensor's extrinsics.
    masks: ``truth`` reads ``truth/masks/depth/<stamp>.png`` and the class names of
    ``truth/objects.json``.
    global_alignment: the association's (``AssociationConfig.global_alignment``). With
    ``fpfh_ransac_icp`` a recording without any pose is taken in its own frame (the base at
    the identity for every image: a fixed station, or a hub whose captures the registration
    places); otherwise it is refused. Raises InputError / CalibrationError on what cannot be
    used.
    """
    recording_path, rig_path, truth = resolve_inspection(inspection)
    if masks == "truth" and truth is None:
        msg = f"{inspection} has no truth/ folder; masks='truth' needs a simulated inspection"
        raise InputError(msg)
    return read_captures(
        recording_path,
        load_rig(rig_path),
        truth=truth,
        config=config,
        masks=masks,
        global_alignment=global_alignment,
    )


def read_captures(
    recording_path: Path | str,
    rig: Rig,
    *,
    truth: Path | None = None,
    config: CaptureConfig | None = None,
    masks: MaskSource = "none",
    global_alignment: str = "icp_from_poses",
) -> list[Capture]:
    """The captures of one recording read with ``rig``, in time order: what
    :func:`load_captures` reads from an inspection folder, given its parts directly (``anomap
    inspect --baseline`` has the recording and the rig at hand). truth: the simulator's
    ``truth/`` folder (masks ``truth`` needs it); the rest as for :func:`load_captures`."""
    cfg = config or CaptureConfig()
    if masks == "truth" and truth is None:
        msg = f"{recording_path} has no truth/ folder; masks='truth' needs a simulated inspection"
        raise InputError(msg)
    with open_recording(recording_path) as recording:
        resolution = resolve_rig(recording, rig)
        depth_s = _sensor_of_kind(resolution, "depth", required=True)
        thermal_s = _sensor_of_kind(resolution, "thermal", required=True)
        rgb_s = _sensor_of_kind(resolution, "rgb", required=False) if cfg.load_rgb else None
        odom_s = _sensor_of_kind(resolution, "odometry", required=False)
        temp_s = _sensor_of_kind(resolution, "env_temperature", required=False)
        hum_s = _sensor_of_kind(resolution, "env_humidity", required=False)
        depth_cam, T_base_depth = _calibrated(depth_s)
        thermal_cam, T_base_thermal = _calibrated(thermal_s)
        depth_units = rig.sensors[depth_s.name].units or "mm"
        thermal_units = rig.sensors[thermal_s.name].units
        topics = [depth_s.topic, thermal_s.topic]
        topics += [s.topic for s in (rgb_s, odom_s, temp_s, hum_s) if s is not None]
        if odom_s is None and "/tf" in recording.topics():
            topics.append("/tf")
        depth_imgs: list[ImageRecord] = []
        thermal_imgs: list[ImageRecord] = []
        rgb_imgs: list[ImageRecord] = []
        poses: list[Any] = []
        temps: list[tuple[int, float]] = []
        hums: list[tuple[int, float]] = []
        for message in recording.messages(topics):
            r = message.record
            if message.topic == depth_s.topic and isinstance(r, ImageRecord):
                depth_imgs.append(r)
            elif message.topic == thermal_s.topic and isinstance(r, ImageRecord):
                thermal_imgs.append(r)
            elif rgb_s is not None and message.topic == rgb_s.topic and isinstance(r, ImageRecord):
                rgb_imgs.append(r)
            elif isinstance(r, ScalarRecord):
                target = temps if r.quantity == "temperature_c" else hums
                target.append((int(r.stamp_ns), float(r.value)))
            elif isinstance(r, TransformRecord) or message.topic == "/tf":
                poses.append(r)
    if not depth_imgs:
        msg = f"{recording_path} has no depth images on {depth_s.topic}"
        raise InputError(msg)
    try:
        trajectory = recorded_trajectory(
            poses, base_frame=resolution.base_frame, from_tf=odom_s is None
        )
    except MappingError as err:
        if global_alignment != "fpfh_ransac_icp":
            base = resolution.base_frame
            where = (
                f"its odometry topic {odom_s.topic} holds no pose"
                if odom_s is not None
                else f"the rig has no odometry sensor and /tf holds no pose of {base!r}"
            )
            msg = (
                f"{recording_path} has no poses ({where}); captures without poses (a fixed "
                "station, a handheld hub) are taken in their own frame and registered only with "
                "association.global_alignment: fpfh_ransac_icp; set it in the change config, "
                "or add the odometry topic to the rig"
            )
            raise InputError(msg) from err
        # no pose source at all: every image in the hub's own frame, placed by registration
        trajectory = None
    labels = _truth_labels(truth) if masks == "truth" and truth is not None else {}
    rays = pixel_rays_z1(depth_cam)
    gap_ns = round(cfg.capture_gap_s * 1e9)
    window_ns = round(cfg.env_window_s * 1e9)

    def poses_at(stamps: NDArray[np.int64]) -> tuple[FloatArray, NDArray[np.bool_]]:
        """``T_map_base`` (K, 4, 4) at ``stamps`` (K,) and which are known; without poses, the
        identity (the base's own frame)."""
        if trajectory is None:
            return np.broadcast_to(np.eye(4), (stamps.size, 4, 4)), np.ones(stamps.size, bool)
        T, ok = interpolate_poses(trajectory, stamps, extrapolate_ns=gap_ns)
        return T, ok

    thermal_stamps = np.array([r.stamp_ns for r in thermal_imgs], dtype=np.int64)
    rgb_stamps = np.array([r.stamp_ns for r in rgb_imgs], dtype=np.int64)
    captures: list[Capture] = []
    for dimg in depth_imgs:
        ti = _nearest(thermal_stamps, dimg.stamp_ns, gap_ns)
        if ti is None:
            continue
        timg = thermal_imgs[ti]
        stamps = np.array([dimg.stamp_ns, timg.stamp_ns], dtype=np.int64)
        T, ok = poses_at(stamps)
        if not ok.all():
            continue
        T_map_depth = T[0] @ T_base_depth
        T_map_thermal = T[1] @ T_base_thermal
        depth_m = depth_to_meters(dimg.pixels, depth_units)
        depth_m[(depth_m < cfg.min_depth_m) | (depth_m > cfg.max_depth_m)] = np.nan
        thermal = image_values(timg, kind="thermal", units=thermal_units)
        thermal_on_depth = sample_onto_depth(
            depth_m, rays, thermal, thermal_cam, np.linalg.inv(T_map_thermal) @ T_map_depth
        )
        mask = None
        if masks == "truth" and truth is not None:
            mask = _truth_mask(truth, depth_s.name, dimg.stamp_ns, depth_m.shape)
        rgb = rgb_cam = T_map_rgb = None
        ri = _nearest(rgb_stamps, dimg.stamp_ns, gap_ns) if rgb_s is not None else None
        if rgb_s is not None and ri is not None:
            rgb_cam, T_base_rgb = _calibrated(rgb_s)
            rimg = rgb_imgs[ri]
            rgb = rgb_colors(rimg.pixels, encoding=rimg.encoding)
            Tr, okr = poses_at(np.array([rimg.stamp_ns], dtype=np.int64))
            T_map_rgb = Tr[0] @ T_base_rgb if okr[0] else None
        captures.append(
            Capture(
                stamp_ns=int(dimg.stamp_ns),
                depth_m=depth_m,
                depth_camera=depth_cam,
                rays_z1=rays,
                T_map_cam=T_map_depth,
                thermal_c=thermal_on_depth,
                temperature_c=_ambient(temps, dimg.stamp_ns, window_ns),
                humidity=_ambient(hums, dimg.stamp_ns, window_ns),
                instance_mask=mask,
                instance_labels=labels,
                rgb=rgb,
                rgb_camera=rgb_cam,
                T_map_rgb=T_map_rgb,
            )
        )
    if not captures:
        msg = (
            f"{recording_path}: no depth image has a thermal image within "
            f"{cfg.capture_gap_s} s and a pose; check the rig's topics and the odometry"
        )
        raise InputError(msg)
    return captures


def _truth_labels(truth: Path) -> dict[int, str]:
    path = truth / "objects.json"
    if not path.is_file():
        return {}
    try:
        objects = json.loads(path.read_text())
        return {int(o["instance_id"]): str(o.get("label", "")) for o in objects}
    except (ValueError, KeyError, TypeError, OverflowError) as err:
        msg = f"{path} is not a simulator objects.json ({err}); regenerate the inspection"
        raise InputError(msg) from err


def _truth_mask(
    truth: Path, sensor: str, stamp_ns: int, shape: tuple[int, ...]
) -> NDArray[np.int32]:

    path = truth / "masks" / sensor / f"{stamp_ns}.png"
    if not path.is_file():
        msg = f"no truth mask {path} for the depth image at {stamp_ns}; regenerate the inspection"
        raise InputError(msg)
    mask = read_instance_id_png(path).astype(np.int32)
    if mask.shape != tuple(shape):
        msg = f"the truth mask {path} is {mask.shape}, the depth image {tuple(shape)}"
        raise InputError(msg)
    return mask
