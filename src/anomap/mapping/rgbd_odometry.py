"""RGB-D odometry for rigs with a depth camera and no LiDAR (STF-Inspector's L515 rig).

Frame-to-frame with Open3D's multi-scale RGB-D odometry (``o3d.t.pipelines.odometry
.rgbd_odometry_multi_scale``): the hybrid loss (Park, Zhou & Koltun 2017) where a colour image is
in sync, point-to-plane on the depth alone where it is not. The colour camera is usually a
separate sensor with its own intrinsics (the L515's is 2 cm beside the depth camera), so its
image is first resampled onto the depth camera's pixel grid through the depth (nearest pixel).
The initial guess is the last motion (constant velocity). Depth frames become keyframes and
submaps exactly as LiDAR sweeps do, so the refinement and the map are the same.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.camera import CameraModel
from anomap.core.records import ImageRecord
from anomap.core.trajectory import Trajectory, interpolate_poses
from anomap.core.transforms import invert_T
from anomap.errors import MappingError
from anomap.mapping.config import KeyframeConfig, MapConfig, RgbdOdometryConfig
from anomap.mapping.keyframes import (
    Keyframe,
    KeyframeBuilder,
    resolve_keyframe_config,
    voxel_downsample,
)
from anomap.mapping.odometry import motion_rates, scale_motion

FloatArray = NDArray[np.float64]
ProgressCallback = Callable[[int, int | None], None]

_NS = 1_000_000_000
#: Colour frames kept to pair with depth frames that arrive later.
_COLOR_BUFFER = 8
#: Depth frames held back while none has paired with a colour frame; past this many the
#: odometry registers depth alone (the cameras of this rig do not fire together).
_UNPAIRED_BEFORE_GEOMETRIC = 30


# --------------------------------------------------------------------------------------------
# kernels


def depth_to_meters(pixels: NDArray[np.generic], units: str) -> NDArray[np.float32]:
    """A depth image (H, W) as metres float32, NaN where there is no return (0, NaN, inf)."""
    d = np.asarray(pixels, dtype=np.float32)
    if units == "mm":
        d = d / 1000.0
    out: NDArray[np.float32] = np.where(np.isfinite(d) & (d > 0), d, np.nan).astype(np.float32)
    return out


def pixel_rays(K: FloatArray, width: int, height: int) -> FloatArray:
    """Rays (H*W, 3) with z = 1 through each pixel centre of a pinhole ``K: (3, 3)``."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    x = (u.reshape(-1) - K[0, 2]) / K[0, 0]
    y = (v.reshape(-1) - K[1, 2]) / K[1, 1]
    return np.stack([x, y, np.ones_like(x)], axis=1)


def depth_points(
    depth_m: NDArray[np.float32], rays: FloatArray, *, min_m: float, max_m: float
) -> FloatArray:
    """Points (N, 3) of the valid pixels of ``depth_m: (H, W)`` in the camera's optical frame."""
    d = depth_m.reshape(-1).astype(np.float64)
    keep = np.isfinite(d) & (d >= min_m) & (d <= max_m)
    out: FloatArray = rays[keep] * d[keep, None]
    return out


def color_on_depth(
    depth_m: NDArray[np.float32],
    depth_K: FloatArray,
    color: NDArray[np.generic],
    color_camera: CameraModel,
    T_color_depth: FloatArray,
) -> NDArray[np.float32]:
    """The colour image's luminance (H, W) float32 in [0, 1], resampled onto the depth image's
    pixels through their depth (bilinear; 0 where unseen)."""
    h, w = depth_m.shape
    rays = pixel_rays(depth_K, w, h)
    d = depth_m.reshape(-1).astype(np.float64)
    ok = np.isfinite(d)
    pts = rays[ok] * d[ok, None]
    pts_c = pts @ T_color_depth[:3, :3].T + T_color_depth[:3, 3]
    uv, valid = color_camera.project(pts_c)
    gray = np.asarray(color, dtype=np.float32)
    if gray.ndim == 3:
        gray = gray[..., :3].mean(axis=2)
    scale = 255.0 if np.asarray(color).dtype == np.uint8 else float(max(gray.max(), 1.0))
    gh, gw = gray.shape
    x = np.nan_to_num(uv[:, 0], nan=-1.0)
    y = np.nan_to_num(uv[:, 1], nan=-1.0)
    inside = valid & (x >= 0) & (x <= gw - 1) & (y >= 0) & (y <= gh - 1)
    x0 = np.clip(np.floor(x[inside]).astype(np.int64), 0, gw - 2)
    y0 = np.clip(np.floor(y[inside]).astype(np.int64), 0, gh - 2)
    fx = x[inside] - x0
    fy = y[inside] - y0
    value = (
        gray[y0, x0] * (1 - fx) * (1 - fy)
        + gray[y0, x0 + 1] * fx * (1 - fy)
        + gray[y0 + 1, x0] * (1 - fx) * fy
        + gray[y0 + 1, x0 + 1] * fx * fy
    )
    out = np.zeros(h * w, dtype=np.float32)
    out[np.flatnonzero(ok)[inside]] = value / scale
    return out.reshape(h, w)


def depth_consistency(
    source_depth: NDArray[np.float32],
    target_depth: NDArray[np.float32],
    K: FloatArray,
    T_target_source: FloatArray,
    *,
    max_diff_m: float,
    stride: int = 4,
) -> float:
    """Fraction of the source's depth pixels (every ``stride``-th) that, moved by
    ``T_target_source`` and projected into the target, land within ``max_diff_m`` of the
    target's depth there: how well two registered depth frames agree (1 = perfectly)."""
    h, w = source_depth.shape
    rays = pixel_rays(K, w, h).reshape(h, w, 3)[::stride, ::stride].reshape(-1, 3)
    d = source_depth[::stride, ::stride].reshape(-1).astype(np.float64)
    ok = d > 0
    if not bool(ok.any()) or not np.isfinite(T_target_source).all():
        return 0.0
    p = rays[ok] * d[ok, None] @ T_target_source[:3, :3].T + T_target_source[:3, 3]
    z = p[:, 2]
    front = z > 1e-6
    u = np.rint(K[0, 0] * p[front, 0] / z[front] + K[0, 2]).astype(np.int64)
    v = np.rint(K[1, 1] * p[front, 1] / z[front] + K[1, 2]).astype(np.int64)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    dt = target_depth[v[inside], u[inside]].astype(np.float64)
    agree = (dt > 0) & (np.abs(dt - z[front][inside]) <= max_diff_m)
    return float(agree.sum()) / float(ok.sum())


def register_rgbd(
    source: tuple[NDArray[np.float32], NDArray[np.float32]],
    target: tuple[NDArray[np.float32], NDArray[np.float32]],
    K: FloatArray,
    T_guess: FloatArray,
    *,
    method: Literal["hybrid", "intensity", "point_to_plane"],
    config: RgbdOdometryConfig,
) -> tuple[FloatArray, float | None]:
    """``T_target_source`` (4, 4) between two frames ``(intensity (H, W) in [0, 1], depth (H, W)
    metres, 0 where none)``, and the fraction of the source's depth pixels matched (Open3D's
    fitness, or :func:`depth_consistency` for the colour methods).

    ``hybrid``/``intensity``: Open3D's ``compute_rgbd_odometry`` with the Jacobian of the hybrid
    or the colour term; ``point_to_plane``: the tensor ``rgbd_odometry_multi_scale`` on the
    depth alone. A failed registration gives a NaN transform.
    """
    import open3d as o3d

    h, w = source[1].shape
    if method == "point_to_plane":
        odo_t = o3d.t.pipelines.odometry

        def image(frame: tuple[NDArray[np.float32], NDArray[np.float32]]) -> Any:
            rgb = np.ascontiguousarray(np.repeat(frame[0][..., None], 3, axis=2))
            depth = np.ascontiguousarray(frame[1][..., None])
            return o3d.t.geometry.RGBDImage(
                o3d.t.geometry.Image(o3d.core.Tensor.from_numpy(rgb)),
                o3d.t.geometry.Image(o3d.core.Tensor.from_numpy(depth)),
            )

        result = odo_t.rgbd_odometry_multi_scale(
            image(source),
            image(target),
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(K)),
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(T_guess)),
            depth_scale=1.0,
            depth_max=config.depth_max_m,
            criteria_list=[odo_t.OdometryConvergenceCriteria(n) for n in config.iterations],
            method=odo_t.Method.PointToPlane,
        )
        valid = max(float(np.mean(source[1] > 0)), 1e-6)  # Open3D counts over all pixels
        T: FloatArray = result.transformation.numpy().astype(np.float64)
        return T, float(result.fitness) / valid
    odo = o3d.pipelines.odometry

    def legacy(frame: tuple[NDArray[np.float32], NDArray[np.float32]]) -> Any:
        rgbd = o3d.geometry.RGBDImage()
        rgbd.color = o3d.geometry.Image(np.ascontiguousarray(frame[0]))  # type: ignore[call-overload]
        rgbd.depth = o3d.geometry.Image(np.ascontiguousarray(frame[1]))  # type: ignore[call-overload]
        return rgbd

    jacobian = (
        odo.RGBDOdometryJacobianFromHybridTerm()
        if method == "hybrid"
        else odo.RGBDOdometryJacobianFromColorTerm()
    )
    option = odo.OdometryOption(
        iteration_number_per_pyramid_level=o3d.utility.IntVector(list(config.iterations)),
        depth_diff_max=config.depth_diff_max_m,
        depth_min=config.depth_min_m,
        depth_max=config.depth_max_m,
    )
    intrinsic = o3d.camera.PinholeCameraIntrinsic(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    success, T_legacy, _ = odo.compute_rgbd_odometry(
        legacy(source), legacy(target), intrinsic, T_guess, jacobian, option
    )
    if not success:
        return np.full((4, 4), np.nan), 0.0
    T_out = np.asarray(T_legacy, dtype=np.float64)
    fitness = depth_consistency(
        source[1], target[1], K, T_out, max_diff_m=3.0 * config.depth_diff_max_m
    )
    return T_out, fitness


# --------------------------------------------------------------------------------------------
# odometry


@dataclass(frozen=True, slots=True)
class _DepthFrame:
    index: int
    stamp_ns: int
    T_odom_lidar: FloatArray  # named as SweepLike wants: the camera pose
    T_odom_lidar_end: FloatArray
    points_end: FloatArray


@dataclass(frozen=True, slots=True)
class RgbdOdometryResult:
    """stamps_ns: (S,) depth stamps; T_odom_camera: (S, 4, 4), odom = the first depth frame."""

    stamps_ns: NDArray[np.int64]
    T_odom_camera: FloatArray
    keyframes: tuple[Keyframe, ...]
    keyframe_config: KeyframeConfig
    stats: dict[str, Any]


def run_rgbd_odometry(
    records: Iterable[ImageRecord],
    *,
    depth_topic_frame: str,
    depth_camera: CameraModel,
    depth_units: str,
    color_frame: str | None,
    color_camera: CameraModel | None = None,
    T_depth_color: FloatArray | None,
    config: RgbdOdometryConfig,
    keyframe_config: KeyframeConfig,
    progress: ProgressCallback | None = None,
    total_frames: int | None = None,
) -> RgbdOdometryResult:
    """Frame-to-frame RGB-D odometry over depth (and colour) images in log order.

    Images whose frame_id is ``depth_topic_frame`` are depth, ``color_frame`` colour. Raises
    MappingError when a frame does not register (fitness below ``min_fitness``, or an
    implausible motion): the odometry is lost there.
    """
    started = time.perf_counter()
    K = np.asarray(depth_camera.K, dtype=np.float64)
    rays = pixel_rays(K, depth_camera.width, depth_camera.height)
    kf_cfg = resolve_keyframe_config(keyframe_config, voxel_m=config.voxel_size_m)
    builder = KeyframeBuilder(kf_cfg)
    colors: deque[ImageRecord] = deque(maxlen=_COLOR_BUFFER)
    pending: deque[tuple[int, ImageRecord]] = deque()
    T_color_depth = invert_T(T_depth_color) if T_depth_color is not None else None
    state: dict[str, Any] = {"prev": None, "T": np.eye(4), "delta": np.eye(4), "dt": 0.1}
    stamps: list[int] = []
    poses: list[FloatArray] = []
    hybrid = 0
    n_depth = 0
    use_color = (
        config.method != "point_to_plane"
        and color_frame is not None
        and color_camera is not None
        and T_depth_color is not None
    )
    skipped_unpaired = [0]
    # depth frames held back while no colour frame has paired yet: if none ever pairs (a rig
    # whose cameras fire apart, e.g. stop-and-capture at 0.2 s offsets), they are registered
    # geometrically instead of being lost
    unpaired: list[tuple[int, ImageRecord]] = []
    mode = {"geometric": False, "paired_seen": False}

    def rgbd(depth: ImageRecord) -> tuple[Any, bool]:
        depth_m = depth_to_meters(depth.pixels, depth_units)
        gray = np.zeros(depth_m.shape, dtype=np.float32)
        paired = False
        if color_camera is not None and T_color_depth is not None and colors:
            nearest = min(colors, key=lambda c: abs(c.stamp_ns - depth.stamp_ns))
            if abs(nearest.stamp_ns - depth.stamp_ns) <= config.max_sync_s * _NS:
                gray = color_on_depth(depth_m, K, nearest.pixels, color_camera, T_color_depth)
                paired = True
        # invalid and out-of-range depth zeroed (Open3D reads 0 as no depth)
        clean = np.nan_to_num(depth_m, nan=0.0)
        in_range = (clean >= config.depth_min_m) & (clean <= config.depth_max_m)
        clean = np.where(in_range, clean, 0.0).astype(np.float32)
        valid = float(np.mean(in_range))
        return ((gray.astype(np.float32), clean), depth_m, valid), paired

    def process(index: int, depth: ImageRecord) -> None:
        nonlocal hybrid
        (image, depth_m, _), paired = rgbd(depth)
        if use_color and not paired and not mode["geometric"]:
            if not mode["paired_seen"]:
                unpaired.append((index, depth))
                if len(unpaired) > _UNPAIRED_BEFORE_GEOMETRIC:
                    go_geometric()
                return
            skipped_unpaired[0] += 1
            return  # odometry on colour-paired frames only; the map interpolates the others
        if paired:
            mode["paired_seen"] = True
            unpaired.clear()
        prev = state["prev"]
        if prev is not None:
            prev_stamp, prev_image, prev_paired = prev
            dt = (depth.stamp_ns - prev_stamp) / _NS
            if dt <= 0:
                return
            if dt > config.max_time_jump_s:
                msg = (
                    f"odometry lost at depth frame {index} (stamp {depth.stamp_ns} ns): {dt:.2f}"
                    f" s since the last frame, more than rgbd_odometry.max_time_jump_s="
                    f"{config.max_time_jump_s}; split the recording at the gap"
                )
                raise MappingError(msg)
            method = config.method if paired and prev_paired else "point_to_plane"
            guess = scale_motion(state["delta"], dt / state["dt"])  # T_prev_cur, source->target
            T_prev_cur, fitness = register_rgbd(
                image, prev_image, K, guess, method=method, config=config
            )
            speed, _ = motion_rates(T_prev_cur, dt)
            failed = not np.isfinite(T_prev_cur).all()
            if failed or (fitness is not None and fitness < config.min_fitness):
                why = (
                    "Open3D's RGB-D odometry did not converge"
                    if failed or fitness is None
                    else f"RGB-D odometry matched {fitness:.0%} of the pixels with depth "
                    f"(needs {config.min_fitness:.0%})"
                )
                msg = (
                    f"odometry lost at depth frame {index} (stamp {depth.stamp_ns} ns): {why}; "
                    "the view changed too fast or shows too little structure: check the "
                    "recording there, or use --poses recording"
                )
                raise MappingError(msg)
            if speed > config.max_speed_m_s:
                msg = (
                    f"odometry lost at depth frame {index} (stamp {depth.stamp_ns} ns): RGB-D "
                    f"odometry implies {speed:.1f} m/s (max_speed_m_s={config.max_speed_m_s}); "
                    "the frames matched the wrong place: check the recording there"
                )
                raise MappingError(msg)
            hybrid += int(method != "point_to_plane")
            state["delta"] = T_prev_cur
            state["dt"] = dt
            state["T"] = state["T"] @ T_prev_cur
        state["prev"] = (depth.stamp_ns, image, paired)
        T = state["T"].copy()
        points = depth_points(depth_m, rays, min_m=config.depth_min_m, max_m=config.depth_max_m)
        points = voxel_downsample(points, float(kf_cfg.submap_voxel_m or 0.025))
        builder.add(_DepthFrame(index, depth.stamp_ns, T, T, points))
        stamps.append(depth.stamp_ns)
        poses.append(T)
        if progress is not None:
            progress(index, total_frames)

    def go_geometric() -> None:
        """No colour frame pairs with the depth frames: register depth alone from now on,
        the frames held back first."""
        mode["geometric"] = True
        held = list(unpaired)
        unpaired.clear()
        for index, depth in held:
            process(index, depth)

    for record in records:
        if color_frame is not None and record.frame_id == color_frame:
            colors.append(record)
        elif record.frame_id == depth_topic_frame:
            pending.append((n_depth, record))
            n_depth += 1
        # a depth frame waits for the colour frame after it (or a full buffer)
        while pending and (
            color_frame is None
            or (colors and colors[-1].stamp_ns >= pending[0][1].stamp_ns)
            or len(pending) > _COLOR_BUFFER
        ):
            process(*pending.popleft())
    while pending:
        process(*pending.popleft())
    if not stamps and unpaired:
        go_geometric()
    if not stamps:
        msg = "no depth frame in the recording; check the depth camera's topic in the rig"
        raise MappingError(msg)
    return RgbdOdometryResult(
        stamps_ns=np.asarray(stamps, dtype=np.int64),
        T_odom_camera=np.stack(poses),
        keyframes=builder.finish(),
        keyframe_config=kf_cfg,
        stats={
            "frames": n_depth,
            "registered": len(stamps),
            "hybrid": hybrid,
            "without_colour": skipped_unpaired[0],
            "geometric_only": mode["geometric"],
            "seconds": round(time.perf_counter() - started, 3),
        },
    )


def add_depth_frames(
    voxels: Any,
    records: Iterable[ImageRecord],
    *,
    trajectory: Trajectory,
    camera: CameraModel | None,
    depth_units: str,
    config: MapConfig,
    odometry_config: RgbdOdometryConfig,
    progress: ProgressCallback | None = None,
    total: int | None = None,
) -> None:
    """Add every ``map_stride``-th depth frame at its pose on ``trajectory`` (T_map_camera) to
    ``voxels`` (a :class:`anomap.mapping.map_builder.VoxelMap`)."""
    if camera is None:
        return
    rays = pixel_rays(np.asarray(camera.K), camera.width, camera.height)
    max_m = min(config.max_range_m or odometry_config.depth_max_m, odometry_config.depth_max_m)
    for n, record in enumerate(records):
        if progress is not None:
            progress(n, total)
        if n % odometry_config.map_stride:
            continue
        T, ok = interpolate_poses(trajectory, np.array([record.stamp_ns]), max_gap_ns=_NS)
        if not bool(ok[0]):
            continue
        pts = depth_points(
            depth_to_meters(record.pixels, depth_units),
            rays,
            min_m=max(config.min_range_m, odometry_config.depth_min_m),
            max_m=max_m,
        )
        world = pts @ T[0, :3, :3].T + T[0, :3, 3]
        voxels.add(world, T[0, :3, 3])
