"""RGB-D odometry (Open3D) for a depth camera without LiDAR, on frames ray-cast in a textured
room, with the colour camera beside the depth camera as on an L515."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from anomap.core.camera import PinholeCamera
from anomap.core.records import ImageRecord
from anomap.core.transforms import invert_T, make_T
from anomap.errors import MappingError
from anomap.mapping.config import KeyframeConfig, RgbdOdometryConfig
from anomap.mapping.rgbd_odometry import run_rgbd_odometry

S = 1_000_000_000
W, H = 240, 180
CAMERA = PinholeCamera.from_fov(W, H, hfov_deg=70.0, vfov_deg=55.0)
# the colour camera 2 cm to the right of the depth camera, same orientation
T_DEPTH_COLOR = make_T(np.eye(3), [0.02, 0.0, 0.0])
# optical frame (x right, y down, z forward) in a z-up body
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _scene():  # type: ignore[no-untyped-def]
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    room = o3d.geometry.TriangleMesh.create_box(4.4, 4.0, 2.6)  # the L515 sees every wall
    room.translate((-1.2, -2.0, 0.0))
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(room))
    for (x, y), size in (((1.2, 0.6), 0.5), ((1.8, -0.8), 0.7), ((0.5, 1.4), 0.4)):
        box = o3d.geometry.TriangleMesh.create_box(size, size, 1.2 * size)
        box.translate((x, y, 0.0))
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(box))
    return scene


def _render(scene, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    import open3d as o3d

    u, v = np.meshgrid(np.arange(W) + 0.0, np.arange(H) + 0.0)
    K = CAMERA.K
    rays_c = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    dirs = rays_c.reshape(-1, 3) @ T_world_cam[:3, :3].T
    origins = np.broadcast_to(T_world_cam[:3, 3], dirs.shape)
    rays = o3d.core.Tensor(np.hstack([origins, dirs]).astype(np.float32))
    t = scene.cast_rays(rays)["t_hit"].numpy().astype(np.float64)
    depth = np.where(np.isfinite(t), t, 0.0).reshape(H, W)  # rays have z = 1: t is the depth
    hit = origins + dirs * np.where(np.isfinite(t), t, 0.0)[:, None]
    # a texture painted on the surfaces (in the world frame)
    gray = 0.5 + 0.25 * np.sin(9.0 * hit[:, 0] + 4.0 * hit[:, 2]) + 0.25 * np.sin(7.0 * hit[:, 1])
    return depth, np.clip(gray.reshape(H, W), 0, 1)


def frames(n: int = 24, *, jump_at: int | None = None) -> tuple[list[ImageRecord], np.ndarray]:
    """Depth (10 Hz, 16UC1 mm) and colour (rgb8) frames of a camera walking and turning."""
    scene = _scene()
    records: list[ImageRecord] = []
    poses = []
    for k in range(n):
        t = k / 10.0
        yaw = np.radians(-160.0) + np.radians(12.0) * t
        position = np.array([2.2 - 0.25 * t, 0.2 * t, 1.2])
        if jump_at is not None and k >= jump_at:
            position = position + np.array([-1.0, 1.2, 0.0])  # teleported, and turned
            yaw += np.radians(50.0)
        T_world_body = make_T(Rotation.from_euler("z", yaw).as_matrix(), position)
        T_world_depth = T_world_body @ make_T(R_BODY_OPTICAL, [0.0, 0.0, 0.0])
        stamp = k * S // 10
        depth, _ = _render(scene, T_world_depth)
        _, gray = _render(scene, T_world_depth @ T_DEPTH_COLOR)
        # the colour image is rendered at the colour camera; hits of the depth camera's rays
        # are re-sampled onto it by the odometry
        rgb = np.repeat((255 * gray)[..., None], 3, axis=2).astype(np.uint8)
        records.append(ImageRecord(stamp + 2_000_000, "color", "rgb8", rgb))
        records.append(
            ImageRecord(stamp, "depth", "16UC1", np.rint(depth * 1000).astype(np.uint16))
        )
        poses.append(T_world_depth)
    return records, np.stack(poses)


def run(records: list[ImageRecord], **config: object):  # type: ignore[no-untyped-def]
    return run_rgbd_odometry(
        records,
        depth_topic_frame="depth",
        depth_camera=CAMERA,
        depth_units="mm",
        color_frame="color",
        color_camera=CAMERA,
        T_depth_color=T_DEPTH_COLOR,
        config=RgbdOdometryConfig.model_validate(config),
        keyframe_config=KeyframeConfig(),
    )


@pytest.mark.parametrize("method", ["hybrid", "point_to_plane"])
def test_rgbd_odometry_follows_the_camera(method: str) -> None:
    records, truth = frames()
    result = run(records, method=method)
    assert len(result.stamps_ns) == len(truth)
    # relative to the first frame, like the truth
    truth_rel = invert_T(truth[0]) @ truth
    err = np.linalg.norm(result.T_odom_camera[:, :3, 3] - truth_rel[:, :3, 3], axis=1)
    # the depth alone fits this room's geometry best; the photometric term of Open3D's hybrid
    # Jacobian, on a colour image re-sampled from a camera 2 cm away, drifts a little more
    limit_m = 0.03 if method == "point_to_plane" else 0.06
    assert err.max() < limit_m
    if method == "hybrid":
        assert result.stats["hybrid"] == len(truth) - 1


def test_rgbd_odometry_stops_where_the_view_jumps() -> None:
    records, _ = frames(12, jump_at=8)
    with pytest.raises(
        MappingError, match=r"odometry lost at depth frame 8 \(stamp 800000000 ns\)"
    ):
        run(records)


def test_map_from_a_depth_camera_rig(tmp_path: Path) -> None:
    """``--poses rgbd`` end to end: a recording with a depth and a colour camera, no LiDAR."""
    from anomap.cli.main import main
    from anomap.core.records import CameraInfoRecord, TransformRecord, TransformsRecord
    from anomap.io.recording.encode import CAMERA_INFO, IMAGE, TF_MESSAGE
    from anomap.io.recording.writer import open_writer
    from anomap.io.trajectory import read_tum

    records, truth = frames(16)
    K = CAMERA.K
    P = np.hstack([K, np.zeros((3, 1))])
    T_base_depth = make_T(R_BODY_OPTICAL, [0.3, 0.0, 0.2])
    recording = tmp_path / "recording"
    with open_writer(recording, format="ros2-sqlite3") as writer:
        for topic, msgtype in (
            ("/tf_static", TF_MESSAGE),
            ("/camera/depth/image_rect_raw", IMAGE),
            ("/camera/depth/camera_info", CAMERA_INFO),
            ("/camera/color/image_raw", IMAGE),
            ("/camera/color/camera_info", CAMERA_INFO),
        ):
            writer.add_topic(topic, msgtype, latched=topic == "/tf_static")
        writer.write(
            "/tf_static",
            TransformsRecord(
                0,
                (
                    TransformRecord(0, "base_link", "depth", T_base_depth, static=True),
                    TransformRecord(0, "depth", "color", T_DEPTH_COLOR, static=True),
                ),
            ),
        )
        for r in records:
            side = "color" if r.frame_id == "color" else "depth"
            info = CameraInfoRecord(
                r.stamp_ns, r.frame_id, W, H, "none", np.zeros(0), K, np.eye(3), P
            )
            image_topic = (
                "/camera/color/image_raw" if side == "color" else "/camera/depth/image_rect_raw"
            )
            writer.write(f"/camera/{side}/camera_info", info, log_ns=r.stamp_ns + 10_000_000)
            writer.write(image_topic, r, log_ns=r.stamp_ns + 10_000_000)
    rig = tmp_path / "rig.yaml"
    rig.write_text(
        "sensors:\n"
        "  depth: {kind: depth, topic: /camera/depth/image_rect_raw, units: mm}\n"
        "  rgb: {kind: rgb, topic: /camera/color/image_raw}\n"
    )
    out = tmp_path / "map"
    assert main(["map", str(recording), "--rig", str(rig), "--out", str(out)]) == 0
    trajectory = read_tum(out / "trajectory.tum")
    assert len(trajectory) == 16
    # base_link moved as the camera did: 0.25 m/s back along x, 0.2 m/s along y, for 1.5 s
    T_world_base = truth @ invert_T(T_base_depth)
    travelled = np.linalg.norm(T_world_base[-1, :3, 3] - T_world_base[0, :3, 3])
    assert np.linalg.norm(trajectory.T_ref_body[-1, :3, 3]) == pytest.approx(travelled, abs=0.05)
    # the map: the floor 1.2 m below the camera, 1.0 m below base_link, level in the map frame
    from anomap.io.pointcloud import read_point_cloud

    cloud = read_point_cloud(out / "map.ply")
    assert len(cloud) > 1000
    floor = cloud.positions[cloud.fields["normals"][:, 2] > 0.95]
    assert np.median(floor[:, 2]) == pytest.approx(-1.0, abs=0.03)
    assert np.percentile(np.abs(floor[:, 2] + 1.0), 90) < 0.05
