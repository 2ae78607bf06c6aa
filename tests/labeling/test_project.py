"""Images onto the map: the cover test, occlusion, the three modes, every camera model, and the
real parking-garage case (Charron et al.'s own test data)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anomap.core.camera import CameraModel, DoubleSphereCamera, PinholeCamera
from anomap.core.trajectory import Trajectory, interpolate_poses
from anomap.core.transforms import invert_T
from anomap.errors import InputError
from anomap.labeling.project import (
    _chord2,
    _cone_chord2,
    pixel_rays,
    project_image_to_points,
    sample_image,
)

R_HIT = 0.01


def _look_at(eye: tuple[float, float, float], target: tuple[float, float, float]) -> np.ndarray:
    """T_map_cam of an optical frame (x right, y down, z forward) at ``eye`` facing ``target``,
    z up in the map."""
    e = np.asarray(eye, dtype=float)
    f = np.asarray(target, dtype=float) - e
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = r, np.cross(f, r), f, e
    return T


def _grid(x: tuple[float, float], y: tuple[float, float], z: float, step: float) -> np.ndarray:
    """A plane z = const of points every ``step`` m (camera frame: z forward)."""
    xs = np.arange(x[0], x[1] + 1e-9, step)
    ys = np.arange(y[0], y[1] + 1e-9, step)
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)


def _agreement(a: np.ndarray, b: np.ndarray) -> float:
    """Share of the points labelled by either that both label (1.0 when neither labels any)."""
    either = a | b
    return float((a == b)[either].mean()) if either.any() else 1.0


# -- the cover test ----------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    rho=st.floats(0.2, 50.0),
    angle=st.floats(0.0, 0.2),
    az=st.floats(0.0, 2 * math.pi),
)
def test_chord_test_is_the_hit_radius_in_front(rho: float, angle: float, az: float) -> None:
    """chord^2 <= kappa  <=>  the ray passes within R of the point, in front of the camera."""
    ray = np.array([[0.0, 0.0, 1.0]], dtype=np.float32)
    u = np.array([math.sin(angle) * math.cos(az), math.sin(angle) * math.sin(az), math.cos(angle)])
    q = rho * u
    perp = math.hypot(q[0], q[1])  # distance of q from the ray along +z
    c2 = _chord2(u[0:1], u[1:2], u[2:3], ray)[0]
    kappa = _cone_chord2(np.array([rho]), R_HIT)[0]
    if abs(perp - R_HIT) > 1e-9 * rho:
        assert (c2 <= kappa) == (perp <= R_HIT and q[2] > 0)


def test_pixel_rays_are_the_models_unprojection() -> None:
    cam = PinholeCamera(64, 48, 50.0, 50.0, 31.5, 23.5, "plumb_bob", (-0.2, 0.05, 0.001, 0.0, 0.0))
    rays = pixel_rays(cam)
    assert rays.shape == (64 * 48, 3) and rays.dtype == np.float32
    ref, ok = cam.unproject([[10.0, 20.0], [63.0, 47.0]])
    assert ok.all()
    np.testing.assert_allclose(rays[[20 * 64 + 10, 47 * 64 + 63]], ref, atol=1e-7)
    assert pixel_rays(cam) is rays  # cached per model


# -- occlusion ---------------------------------------------------------------------------------


def _plate_and_wall() -> tuple[PinholeCamera, np.ndarray, np.ndarray]:
    """A plate 2 m in front of the camera hiding the middle of a wall 4 m away (5 mm points)."""
    cam = PinholeCamera.from_fov(160, 120, hfov_deg=50.0, vfov_deg=38.0)
    wall = _grid((-1.6, 1.6), (-1.2, 1.2), 4.0, 0.005)
    plate = _grid((-0.3, 0.3), (-0.3, 0.3), 2.0, 0.005)
    pts = np.concatenate([wall, plate])
    is_plate = np.r_[np.zeros(len(wall), bool), np.ones(len(plate), bool)]
    return cam, pts, is_plate


@pytest.mark.parametrize("mode", ["zbuffer", "exact"])
def test_a_point_behind_a_nearer_surface_gets_nothing(mode: str) -> None:
    cam, pts, is_plate = _plate_and_wall()
    proj = project_image_to_points(pts, cam, np.eye(4), hit_radius_m=R_HIT, mode=mode)
    lab = proj.labelled
    # the wall's shadow of the plate, as seen from the camera (scaled by 4/2), shrunk by 2 cm
    x, y = pts[:, 0], pts[:, 1]
    shadow = ~is_plate & (np.abs(x) < 0.58) & (np.abs(y) < 0.58)
    open_wall = ~is_plate & ((np.abs(x) > 0.64) | (np.abs(y) > 0.64))
    assert not lab[shadow].any()
    assert lab[is_plate].mean() > 0.99
    assert lab[open_wall].mean() > 0.99
    # the value comes from the point's own pixel
    np.testing.assert_array_equal(proj.pixel_index, _own(cam, pts)[proj.point_index])


def test_projection_mode_ignores_occlusion_like_seed_001() -> None:
    cam, pts, _ = _plate_and_wall()
    proj = project_image_to_points(pts, cam, np.eye(4), mode="projection")
    assert proj.labelled.sum() == (_own(cam, pts) >= 0).sum()


def _own(cam: CameraModel, pts: np.ndarray) -> np.ndarray:
    uv, _ = cam.project(pts)
    col, row = np.floor(uv[:, 0] + 0.5), np.floor(uv[:, 1] + 0.5)
    inside = np.isfinite(col) & (col >= 0) & (col < cam.width) & (row >= 0) & (row < cam.height)
    own = np.full(len(pts), -1)
    own[inside] = (row[inside] * cam.width + col[inside]).astype(int)
    return own


def test_ranges_and_frustum() -> None:
    cam = PinholeCamera.from_fov(80, 60, hfov_deg=60.0, vfov_deg=45.0)
    pts = np.array(
        [
            [0.0, 0.0, 3.0],  # in view
            [0.0, 0.0, -3.0],  # behind
            [10.0, 0.0, 3.0],  # outside the image
            [0.0, 0.0, 0.05],  # nearer than min_range_m
            [0.1, 0.0, 30.0],  # beyond max_range_m
            [np.nan, 0.0, 2.0],  # not a point
        ]
    )
    for mode in ("zbuffer", "exact", "projection"):
        proj = project_image_to_points(pts, cam, np.eye(4), max_range_m=20.0, mode=mode)
        np.testing.assert_array_equal(proj.point_index, [0])
        assert proj.range_m[0] == pytest.approx(3.0)
        assert proj.view_cos[0] == pytest.approx(1.0)
        empty = project_image_to_points(np.zeros((0, 3)), cam, np.eye(4), mode=mode)
        assert len(empty) == 0 and empty.n_points == 0
        # coincident points: each is its own pixel's first hit
        same = project_image_to_points(np.tile([0.0, 0.0, 2.0], (4, 1)), cam, np.eye(4), mode=mode)
        np.testing.assert_array_equal(same.point_index, [0, 1, 2, 3])


def test_pose_and_shapes_are_checked() -> None:
    cam = PinholeCamera.from_fov(8, 6, hfov_deg=60.0, vfov_deg=45.0)
    with pytest.raises(InputError, match="outside the trajectory"):
        project_image_to_points(np.zeros((3, 3)), cam, np.full((4, 4), np.nan))
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        project_image_to_points(np.zeros((3, 2)), cam, np.eye(4))
    with pytest.raises(InputError, match="hit_radius_m"):
        project_image_to_points(np.zeros((3, 3)), cam, np.eye(4), hit_radius_m=0.0)
    proj = project_image_to_points(np.array([[0.0, 0.0, 2.0]]), cam, np.eye(4))
    with pytest.raises(InputError, match="projected with"):
        sample_image(proj, np.zeros((5, 5)))
    img = np.arange(48, dtype=np.float32).reshape(6, 8)
    assert sample_image(proj, img)[0] == img[proj.rows[0], proj.cols[0]]


# -- the modes agree, for every camera model ---------------------------------------------------

CAMERAS: dict[str, CameraModel] = {
    "pinhole": PinholeCamera(256, 192, 200.0, 200.0, 127.5, 95.5),
    "plumb_bob": PinholeCamera(
        256, 192, 180.0, 181.0, 128.2, 96.7, "plumb_bob", (-0.28, 0.09, 0.0008, -0.0005, -0.012)
    ),
    "equidistant": PinholeCamera(
        256, 192, 110.0, 110.0, 127.5, 95.5, "equidistant", (0.02, -0.01, 0.003, -0.0005)
    ),
    # the parking garage's double sphere camera (F1.json) at 1/8 size
    "double_sphere": DoubleSphereCamera(
        2048, 1536, 647.99, 647.38, 1021.33, 790.65, -0.1645, 0.5899
    ).scaled(0.125),
}


@pytest.fixture(scope="module")
def garage_scene() -> tuple[np.ndarray, np.ndarray, object]:
    """Charron et al.'s garage (sim soffit): a map sampled by rays from four places along a bay,
    with each point's instance id; and the ray caster."""
    from anomap.sim.raycast import SceneRaycaster
    from anomap.sim.scenes import get_scene

    scene = get_scene("soffit").build(seed=0)
    caster = SceneRaycaster(scene, nthreads=1)
    rng = np.random.default_rng(0)
    pts, ids = [], []
    for eye in ((0.5, 3.2, 1.2), (3.0, 3.7, 1.2), (7.0, 3.6, 1.2), (-1.0, 5.0, 1.5)):
        d = rng.normal(size=(20_000, 3))
        hits = caster.cast(np.asarray(eye), d)
        ok = hits.hit & (hits.range_m < 12.0)
        pts.append(hits.point[ok] + rng.normal(scale=0.003, size=(int(ok.sum()), 3)))
        ids.append(hits.instance_id[ok])
    return np.concatenate(pts), np.concatenate(ids), caster


@pytest.mark.parametrize(
    ("name", "delta"),
    [("pinhole", 0.05), ("plumb_bob", 0.2), ("equidistant", 0.05), ("double_sphere", 0.2)],
)
def test_zbuffer_agrees_with_the_exact_reference(name: str, delta: float, garage_scene) -> None:
    pts, _, _ = garage_scene
    cam = CAMERAS[name]
    T_cam_map = invert_T(_look_at((0.0, 3.0, 1.1), (10.0, 4.5, 1.5)))
    # the map is sparse (a few cm): a hit radius to match, or rays slip through walls
    kw = {"hit_radius_m": 0.03, "depth_tolerance_m": delta}
    fast = project_image_to_points(pts, cam, T_cam_map, mode="zbuffer", **kw)
    ref = project_image_to_points(pts, cam, T_cam_map, mode="exact", **kw)
    naive = project_image_to_points(pts, cam, T_cam_map, mode="projection", **kw)
    assert len(ref) > 2000
    assert _agreement(fast.labelled, ref.labelled) >= 0.99
    # the occlusion test matters here: columns hide parts of the garage
    assert len(naive) > 1.05 * len(ref)


@pytest.fixture(scope="module")
def column_scene() -> tuple[np.ndarray, np.ndarray, object, np.ndarray]:
    """A camera 1.6 m in front of one of the garage's columns, and a map sampled from four
    places around it (1.4 cm median spacing), so that the map holds much the camera cannot see."""
    from anomap.sim.raycast import SceneRaycaster
    from anomap.sim.scenes import get_scene

    scene = get_scene("soffit").build(seed=0)
    caster = SceneRaycaster(scene, nthreads=1)
    cx, cy = scene.metadata["columns_m"][1][:2]
    eye = (cx - 1.6, cy - 0.3, 1.2)
    rng = np.random.default_rng(0)
    pts, ids = [], []
    for e in ((cx + 2.5, cy + 0.5, 1.3), (cx + 1.0, cy - 2.0, 1.0), (cx - 1.0, cy + 2.2, 1.6), eye):
        d = rng.normal(size=(60_000, 3))
        hits = caster.cast(np.asarray(e), d)
        ok = hits.hit & (hits.range_m < 6.0)
        pts.append(hits.point[ok] + rng.normal(scale=0.002, size=(int(ok.sum()), 3)))
        ids.append(hits.instance_id[ok])
    return np.concatenate(pts), np.concatenate(ids), caster, _look_at(eye, (cx, cy, 1.0))


@pytest.mark.parametrize("name", ["plumb_bob", "double_sphere"])
def test_labels_are_the_surfaces_the_camera_sees(name: str, column_scene) -> None:
    """The instance each pixel sees (the ray caster's truth mask) is the labelled point's own;
    plain projection (TA-Mapping) paints the column onto the wall behind it."""
    from anomap.sim.sensors._common import cast_camera

    pts, ids, caster, T_map_cam = column_scene
    cam = CAMERAS[name]
    truth = cast_camera(caster, cam, T_map_cam).hits.instance_id
    T_cam_map = invert_T(T_map_cam)
    proj = project_image_to_points(pts, cam, T_cam_map, hit_radius_m=0.02)
    naive = project_image_to_points(pts, cam, T_cam_map, mode="projection")
    right = float((truth[proj.pixel_index] == ids[proj.point_index]).mean())
    right_naive = float((truth[naive.pixel_index] == ids[naive.point_index]).mean())
    assert right > 0.98
    assert right_naive < 0.8
    assert len(proj) > 0.5 * len(naive)


# -- the real case: Charron et al.'s parking garage ------------------------------------------------


def _garage_case(shared_data: Path) -> dict[str, object]:
    import cv2

    from anomap.io.pointcloud import read_point_cloud
    from anomap.rig.intrinsics import load_intrinsics_file

    root = shared_data / "labeling" / "beam_parking_garage"
    cam = load_intrinsics_file(root / "calibration" / "intrinsics" / "F1.json")
    extr = json.loads((root / "calibration" / "extrinsics" / "extrinsics.json").read_text())
    T_lidar_cam = next(
        np.asarray(c["transform"], dtype=float).reshape(4, 4)
        for c in extr["calibrations"]
        if c["to_frame"] == "lidar_h_link" and c["from_frame"] == "F1_link"
    )
    poses = json.loads((root / "poses.json").read_text())
    traj = Trajectory(
        np.array([p["time_stamp_sec"] * 10**9 + p["time_stamp_nsec"] for p in poses["poses"]]),
        np.stack([np.asarray(p["transform"], dtype=float).reshape(4, 4) for p in poses["poses"]]),
        frame_id=poses["fixed_frame"],
        child_frame=poses["moving_frame"],
    )
    image_dir = root / "images" / "ImageBridge1"
    stamp = int(json.loads((image_dir / "ImageInfo.json").read_text())["time_stamp"])
    T_odom_lidar, ok = interpolate_poses(traj, [stamp])
    assert ok[0]
    mask = cv2.imread(str(image_dir / "BGRMask.jpg"), cv2.IMREAD_GRAYSCALE)
    return {
        "points": read_point_cloud(root / "column_occlusion.pcd").positions,
        "camera": cam,
        "T_cam_map": invert_T(T_odom_lidar[0] @ T_lidar_cam),
        # the mask is a JPEG of ids 0 (sound), 1 and 2 (the crack): any id > 0 is the defect
        "mask": mask > 0,
    }


def test_parking_garage_mask_lands_on_the_crack(shared_data: Path) -> None:
    case = _garage_case(shared_data)
    pts, cam, T = case["points"], case["camera"], case["T_cam_map"]
    assert isinstance(pts, np.ndarray) and isinstance(T, np.ndarray)
    assert isinstance(cam, DoubleSphereCamera)
    proj = project_image_to_points(pts, cam, T)
    # libbeam's own test of this map expects 30041 coloured points (tolerance 40 %)
    assert abs(len(proj) - 30041) < 0.05 * 30041
    defect = sample_image(proj, case["mask"])
    crack = proj.point_index[defect]
    assert 400 < crack.size < 3000
    # the crack is on the column 3.1-3.6 m from the camera, none of it on the wall 9 m behind
    assert proj.range_m[defect].max() < 4.0
    # a crack running down the column (Charron et al. Table 6: 0.2-1.4 m long), within the column's
    # 0.65 m width (Table 9, measurement 6); the map's z is up
    extent = np.ptp(pts[crack], axis=0)
    assert 0.4 < extent[2] < 1.5
    assert np.hypot(extent[0], extent[1]) < 0.65
    # sanity: every labelled crack point projects back inside the mask
    uv, _ = cam.project((T[:3, :3] @ pts[crack].T).T + T[:3, 3])
    px = np.floor(uv + 0.5).astype(int)
    assert case["mask"][px[:, 1], px[:, 0]].all()
    # the wall behind the column is hidden: hardly any of its points is labelled
    rho = np.linalg.norm((T[:3, :3] @ pts.T).T + T[:3, 3], axis=1)
    far = rho > 5.0
    assert proj.labelled[far].mean() < 0.01


def test_parking_garage_fast_agrees_with_exact(shared_data: Path) -> None:
    import cv2

    case = _garage_case(shared_data)
    cam = case["camera"]
    assert isinstance(cam, DoubleSphereCamera)
    half = cam.scaled(0.5)  # the exact reference traces every pixel: half size keeps it ~1 s
    mask = cv2.resize(
        case["mask"].astype(np.uint8), (half.width, half.height), interpolation=cv2.INTER_NEAREST
    )
    fast = project_image_to_points(case["points"], half, case["T_cam_map"])
    ref = project_image_to_points(case["points"], half, case["T_cam_map"], mode="exact")
    assert _agreement(fast.labelled, ref.labelled) >= 0.99
    f_crack = np.zeros(fast.n_points, bool)
    f_crack[fast.point_index[sample_image(fast, mask) > 0]] = True
    r_crack = np.zeros(ref.n_points, bool)
    r_crack[ref.point_index[sample_image(ref, mask) > 0]] = True
    assert r_crack.sum() > 100
    assert _agreement(f_crack, r_crack) >= 0.99


@pytest.mark.parametrize("side", ["left", "top"])
def test_an_occluder_projecting_off_the_image_still_hides(side: str) -> None:
    """A near point just outside the image covers its edge pixels (its cone is wider than the
    gap): the fast method must find it among the occluders, as the reference does."""
    cam = PinholeCamera(64, 48, 60.0, 60.0, 31.5, 23.5)
    # a wall wider than the view (2 m away: +-1.07 m by +-0.8 m)
    wall = _grid((-1.3, 1.3), (-1.0, 1.0), 2.0, 0.01)
    # 1.5 px outside the image at 0.3 m with a 1 cm hit radius: a cone of ~2 px
    u, v = (-1.5, 23.5) if side == "left" else (31.5, -1.5)
    near_z = 0.3
    occluder = np.array([[(u - 31.5) / 60.0 * near_z, (v - 23.5) / 60.0 * near_z, near_z]])
    pts = np.concatenate([wall, occluder])
    kw = {"hit_radius_m": R_HIT, "depth_tolerance_m": 0.05}
    fast = project_image_to_points(pts, cam, np.eye(4), mode="zbuffer", **kw)
    ref = project_image_to_points(pts, cam, np.eye(4), mode="exact", **kw)
    hidden = ~ref.labelled[:-1] & (np.abs(wall[:, 2] - 2.0) < 1e-9)
    # the reference hides some wall points behind the off-image occluder
    in_view = project_image_to_points(wall, cam, np.eye(4), mode="exact", **kw).labelled
    assert (in_view & hidden).sum() > 0
    assert np.array_equal(fast.labelled, ref.labelled)
