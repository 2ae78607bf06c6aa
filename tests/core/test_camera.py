from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anomap.core.camera import (
    CameraModel,
    DoubleSphereCamera,
    PinholeCamera,
    inside_image,
)
from anomap.core.records import CameraInfoRecord
from anomap.errors import CalibrationError, InputError

# beam_parking_garage/calibration/intrinsics/F1.json (Kalibr DOUBLESPHERE), 2048 x 1536.
F1_INTRINSICS = [
    647.9899412130828,
    647.3781180802865,
    1021.3308023687384,
    790.6490602733973,
    -0.1645046092972157,
    0.5898738639140997,
]

PLUMB_BOB = (-0.28, 0.07, 0.001, -0.0005, 0.01)
RATIONAL = (0.5, -0.1, 0.001, -0.0005, 0.02, 0.8, -0.05, 0.01)
EQUIDISTANT = (0.05, -0.01, 0.002, -0.0003)

CAMERAS: dict[str, CameraModel] = {
    "none": PinholeCamera(640, 480, 500.0, 510.0, 319.5, 239.5),
    "plumb_bob": PinholeCamera(640, 480, 500.0, 510.0, 320.0, 240.0, "plumb_bob", PLUMB_BOB),
    "rational": PinholeCamera(
        640, 480, 500.0, 510.0, 320.0, 240.0, "rational_polynomial", RATIONAL
    ),
    "equidistant": PinholeCamera(640, 480, 280.0, 280.0, 320.0, 240.0, "equidistant", EQUIDISTANT),
    "double_sphere": DoubleSphereCamera.from_intrinsics(2048, 1536, F1_INTRINSICS),
}


def random_directions(n: int, max_angle_deg: float, seed: int = 0) -> np.ndarray:
    """Unit vectors within ``max_angle_deg`` of +z, uniform on the sphere cap."""
    rng = np.random.default_rng(seed)
    cos_max = math.cos(math.radians(max_angle_deg))
    z = rng.uniform(cos_max, 1.0, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    s = np.sqrt(1 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


def pixel_grid(cam: CameraModel, nx: int = 41, ny: int = 31) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, cam.width - 1, nx), np.linspace(0, cam.height - 1, ny))
    return np.stack([u.ravel(), v.ravel()], axis=1)


@pytest.mark.parametrize("name", CAMERAS)
def test_unproject_of_project_is_the_ray(name: str) -> None:
    cam = CAMERAS[name]
    assert isinstance(cam, CameraModel)
    rays = random_directions(20_000, 100.0)
    depth = np.random.default_rng(1).uniform(0.2, 50.0, (rays.shape[0], 1))
    uv, valid = cam.project(rays * depth)
    assert valid.sum() > 500, "too few points in the field of view to test"
    back, ok = cam.unproject(uv[valid])
    assert ok.all()
    assert np.allclose(np.linalg.norm(back, axis=1), 1.0, atol=1e-12)
    assert np.abs(back - rays[valid]).max() < 1e-9


@pytest.mark.parametrize("name", CAMERAS)
def test_project_of_unproject_is_the_pixel(name: str) -> None:
    cam = CAMERAS[name]
    uv = pixel_grid(cam)
    rays, ok = cam.unproject(uv)
    assert ok.all()
    uv2, valid = cam.project(rays * 7.0)
    assert valid.all()
    assert np.abs(uv2 - uv).max() < 1e-8


@pytest.mark.parametrize("name", CAMERAS)
def test_points_behind_the_camera_are_invalid(name: str) -> None:
    cam = CAMERAS[name]
    # Well behind: the double sphere lens sees a little past 90 deg, so use > 130 deg.
    rays = random_directions(500, 180.0, seed=2)
    behind = rays[rays[:, 2] < -0.7]
    uv, valid = cam.project(behind * 3.0)
    assert not valid.any()
    assert np.isnan(uv).all()
    uv, valid = cam.project(np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 0.0]]))
    assert not valid.any()


@pytest.mark.parametrize("name", CAMERAS)
def test_optical_axis_hits_principal_point(name: str) -> None:
    cam = CAMERAS[name]
    uv, valid = cam.project(np.array([[0.0, 0.0, 2.0]]))
    assert valid.all()
    assert np.allclose(uv[0], cam.K[:2, 2])


def test_project_outside_image_is_finite_but_invalid() -> None:
    cam = CAMERAS["none"]
    uv, valid = cam.project(np.array([[10.0, 0.0, 1.0], [0.0, 0.0, 1.0]]))
    assert valid.tolist() == [False, True]
    assert np.isfinite(uv).all()


def test_inside_image_pixel_convention() -> None:
    uv = np.array([[-0.5, 0], [-0.51, 0], [639.49, 479.49], [639.5, 0], [np.nan, 0]])
    assert inside_image(uv, 640, 480).tolist() == [True, False, True, False, False]


@pytest.mark.parametrize(
    ("model", "D"),
    [("plumb_bob", PLUMB_BOB), ("rational_polynomial", RATIONAL), ("none", ())],
)
def test_pinhole_matches_cv2_project_points(model: str, D: tuple[float, ...]) -> None:
    cam = PinholeCamera(640, 480, 500.0, 510.0, 320.0, 240.0, model, D)  # type: ignore[arg-type]
    rng = np.random.default_rng(3)
    p = np.c_[rng.uniform(-1, 1, (500, 2)), rng.uniform(1, 3, 500)]
    uv, _ = cam.project(p)
    ref, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), cam.K, np.array(D))
    assert np.abs(uv - ref.reshape(-1, 2)).max() < 1e-9


def test_equidistant_matches_cv2_fisheye_project_points() -> None:
    cam = CAMERAS["equidistant"]
    rng = np.random.default_rng(4)
    p = np.c_[rng.uniform(-2, 2, (500, 2)), rng.uniform(0.5, 3, 500)]
    uv, _ = cam.project(p)
    ref, _ = cv2.fisheye.projectPoints(
        p.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, np.array(EQUIDISTANT)
    )
    assert np.abs(uv - ref.reshape(-1, 2)).max() < 1e-9


CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)


@pytest.mark.parametrize("name", ["plumb_bob", "rational", "equidistant"])
def test_unproject_matches_cv2_undistort_points(name: str) -> None:
    cam = CAMERAS[name]
    assert isinstance(cam, PinholeCamera)
    uv = pixel_grid(cam, 21, 15)
    D = np.array(cam.D)
    src = uv.reshape(-1, 1, 2)
    if cam.distortion_model == "equidistant":
        ref = cv2.fisheye.undistortPoints(src, cam.K, D, criteria=CRITERIA)
    else:
        ref = cv2.undistortPoints(src, cam.K, D, criteria=CRITERIA)
    rays, ok = cam.unproject(uv)
    assert ok.all()
    assert np.abs(rays[:, :2] / rays[:, 2:] - ref.reshape(-1, 2)).max() < 1e-9


def test_folded_distortion_is_invalid_both_ways() -> None:
    # r' = r (1 - 0.4 r^2) peaks at r = sqrt(1/1.2): beyond it points fold back inward.
    cam = PinholeCamera(640, 480, 300.0, 300.0, 320.0, 240.0, "plumb_bob", (-0.4, 0, 0, 0, 0))
    assert cam.max_radius == pytest.approx(math.sqrt(1 / 1.2), rel=1e-3)
    p = np.array([[0.5, 0.0, 1.0], [1.5, 0.0, 1.0]])
    folded_u = 320.0 + 300.0 * 1.5 * (1 - 0.4 * 1.5**2)
    assert 0 < folded_u < 640, "the folded point would land inside the image"
    _, valid = cam.project(p)
    assert valid.tolist() == [True, False]
    # A pixel beyond the largest distorted radius has no inverse: Newton cannot converge.
    r_peak = cam.max_radius * (1 - 0.4 * cam.max_radius**2)
    rays, ok = cam.unproject(np.array([[320.0 + 300.0 * (r_peak + 0.05), 240.0]]))
    assert not ok.any() and np.isnan(rays).all()


def test_from_fov_is_seed_001_eq_4() -> None:
    cam = PinholeCamera.from_fov(640, 512, hfov_deg=90.0, vfov_deg=69.0)
    expected = np.array(
        [
            [640 / (2 * math.tan(math.radians(45.0))), 0, 320.0],
            [0, 512 / (2 * math.tan(math.radians(34.5))), 256.0],
            [0, 0, 1],
        ]
    )
    assert np.allclose(cam.K, expected)
    assert cam.fx == pytest.approx(320.0)
    with pytest.raises(CalibrationError):
        PinholeCamera.from_fov(640, 512, hfov_deg=180.0, vfov_deg=60.0)


def camera_info(model: str, D: list[float], **kw: object) -> CameraInfoRecord:
    K = np.array([[500.0, 0, 320], [0, 510.0, 240], [0, 0, 1]])
    P = np.c_[np.array([[450.0, 0, 330], [0, 460.0, 235], [0, 0, 1]]), np.zeros(3)]
    fields: dict[str, object] = {
        "stamp_ns": 0,
        "frame_id": "cam_optical",
        "width": 640,
        "height": 480,
        "distortion_model": model,
        "D": np.array(D, dtype=np.float64),
        "K": K.ravel(),
        "R": np.eye(3).ravel(),
        "P": P.ravel(),
    }
    fields.update(kw)
    return CameraInfoRecord(**fields)  # type: ignore[arg-type]


def test_from_camera_info_models() -> None:
    cam = PinholeCamera.from_camera_info(camera_info("plumb_bob", list(PLUMB_BOB)))
    assert cam.distortion_model == "plumb_bob" and cam.D == PLUMB_BOB
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (500.0, 510.0, 320.0, 240.0)
    four = PinholeCamera.from_camera_info(camera_info("plumb_bob", [0.1, 0.01, 0.0, 0.0]))
    assert four.D == (0.1, 0.01, 0.0, 0.0, 0.0)
    rat = PinholeCamera.from_camera_info(camera_info("rational_polynomial", list(RATIONAL)))
    assert rat.D == RATIONAL
    fish = PinholeCamera.from_camera_info(camera_info("equidistant", list(EQUIDISTANT)))
    assert fish.distortion_model == "equidistant"
    plain = PinholeCamera.from_camera_info(camera_info("", []))
    assert plain.distortion_model == "none"
    rect = PinholeCamera.from_camera_info(
        camera_info("plumb_bob", list(PLUMB_BOB)), image="rectified"
    )
    assert rect.distortion_model == "none" and (rect.fx, rect.cx) == (450.0, 330.0)


@pytest.mark.parametrize(
    ("model", "D", "needle"),
    [
        ("kannala_brandt", [0.0] * 4, "plumb_bob, rational_polynomial, equidistant"),
        ("plumb_bob", [0.1] * 8, "needs 5"),
        ("rational_polynomial", [0.1] * 5, "needs 8"),
        ("equidistant", [0.1] * 5, "needs 4"),
    ],
)
def test_from_camera_info_rejects_bad_models(model: str, D: list[float], needle: str) -> None:
    with pytest.raises(CalibrationError, match=needle):
        PinholeCamera.from_camera_info(camera_info(model, D))


def test_from_camera_info_rejects_uncalibrated_and_stereo_rectified() -> None:
    with pytest.raises(CalibrationError, match="uncalibrated"):
        PinholeCamera.from_camera_info(camera_info("plumb_bob", [0.0] * 5, K=np.zeros(9)))
    R = cv2.Rodrigues(np.array([0.0, 0.1, 0.0]))[0]
    with pytest.raises(CalibrationError, match="stereo"):
        PinholeCamera.from_camera_info(camera_info("", [], R=R.ravel()), image="rectified")
    with pytest.raises(CalibrationError):
        PinholeCamera.from_camera_info(camera_info("", [], width=0))


def test_constructor_validation() -> None:
    with pytest.raises(CalibrationError):
        PinholeCamera(640, 480, -1.0, 500.0, 320.0, 240.0)
    with pytest.raises(CalibrationError):
        PinholeCamera(640, 480, 500.0, 500.0, 320.0, 240.0, "none", (0.1,))
    with pytest.raises(CalibrationError):
        DoubleSphereCamera(640, 480, 500.0, 500.0, 320.0, 240.0, xi=0.0, alpha=1.5)
    with pytest.raises(CalibrationError):
        DoubleSphereCamera.from_intrinsics(640, 480, F1_INTRINSICS[:5])
    with pytest.raises(InputError):
        CAMERAS["none"].project(np.zeros((3, 2)))
    with pytest.raises(InputError):
        CAMERAS["none"].unproject(np.zeros(2))


@pytest.mark.parametrize("name", CAMERAS)
def test_scaled_camera_maps_pixel_centres(name: str) -> None:
    cam = CAMERAS[name]
    half = cam.scaled(0.5)
    assert (half.width, half.height) == (cam.width // 2, cam.height // 2)
    rays = random_directions(300, 60.0, seed=5)
    uv, valid = cam.project(rays)
    uv_half, _ = half.project(rays)
    assert np.allclose(uv_half[valid], 0.5 * (uv[valid] + 0.5) - 0.5, atol=1e-9)


def test_double_sphere_reduces_to_pinhole_and_unified_model() -> None:
    p = np.c_[np.random.default_rng(6).uniform(-1, 1, (100, 2)), np.full(100, 2.0)]
    # xi = 0, alpha = 0: a pinhole camera (Usenko et al. 2018, Sec. 3).
    pin = DoubleSphereCamera(640, 480, 400.0, 410.0, 320.0, 240.0, xi=0.0, alpha=0.0)
    uv, _ = pin.project(p)
    assert np.allclose(uv, PinholeCamera(640, 480, 400.0, 410.0, 320.0, 240.0).project(p)[0])
    # alpha = 0: the unified camera model u = fx x / (xi |p| + z) + cx.
    ucm = DoubleSphereCamera(640, 480, 400.0, 410.0, 320.0, 240.0, xi=0.7, alpha=0.0)
    uv, _ = ucm.project(p)
    d = np.linalg.norm(p, axis=1)
    assert np.allclose(uv[:, 0], 400.0 * p[:, 0] / (0.7 * d + p[:, 2]) + 320.0)


def test_double_sphere_wide_angle_domain() -> None:
    cam = CAMERAS["double_sphere"]
    assert isinstance(cam, DoubleSphereCamera)
    # F1 sees past 90 deg off axis at the image corners; the model's domain goes further still.
    rays, ok = cam.unproject(np.array([[0.0, 0.0], [2047.0, 1535.0]]))
    assert ok.all() and (rays[:, 2] < 0).all()
    # Beyond r^2 = 1 / (2 alpha - 1) (Eq. 51) there is no ray.
    r_max = math.sqrt(1 / (2 * cam.alpha - 1))
    far = np.array([[cam.cx + cam.fx * (r_max + 0.01), cam.cy]])
    rays, ok = cam.unproject(far)
    assert not ok.any() and np.isnan(rays).all()


def test_f1_intrinsics_match_shared_data(shared_data: Path) -> None:
    path = shared_data / "labeling/beam_parking_garage/calibration/intrinsics/F1.json"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    calib = json.loads(path.read_text())
    assert calib["camera_type"] == "DOUBLESPHERE"
    assert calib["intrinsics"] == F1_INTRINSICS
    cam = DoubleSphereCamera.from_intrinsics(
        calib["image_width"], calib["image_height"], calib["intrinsics"]
    )
    assert cam == CAMERAS["double_sphere"]


@settings(max_examples=25, deadline=None)
@given(
    st.floats(-0.5, 0.5),
    st.floats(-0.2, 0.2),
    st.floats(-0.003, 0.003),
    st.floats(-0.003, 0.003),
    st.floats(-0.05, 0.05),
)
def test_plumb_bob_round_trip_for_random_lenses(
    k1: float, k2: float, p1: float, p2: float, k3: float
) -> None:
    # Includes lenses that fold inside the image: the valid domain must end before the fold.
    cam = PinholeCamera(640, 480, 300.0, 300.0, 320.0, 240.0, "plumb_bob", (k1, k2, p1, p2, k3))
    rays = random_directions(2000, 80.0)
    uv, valid = cam.project(rays)
    back, ok = cam.unproject(uv[valid])
    assert ok.all()
    assert np.abs(back - rays[valid]).max(initial=0.0) < 1e-9
    # Every pixel that has a ray projects back onto itself.
    grid = pixel_grid(cam, 30, 20)
    rays, ok = cam.unproject(grid)
    uv2, valid = cam.project(rays[ok])
    assert valid.all()
    assert np.abs(uv2 - grid[ok]).max(initial=0.0) < 1e-8


@settings(max_examples=25, deadline=None)
@given(st.floats(-0.3, 0.3), st.floats(-0.1, 0.1), st.floats(-0.05, 0.05), st.floats(-0.02, 0.02))
def test_equidistant_round_trip_for_random_lenses(
    k1: float, k2: float, k3: float, k4: float
) -> None:
    cam = PinholeCamera(640, 480, 250.0, 250.0, 320.0, 240.0, "equidistant", (k1, k2, k3, k4))
    rays = random_directions(2000, 89.0)
    uv, valid = cam.project(rays)
    back, ok = cam.unproject(uv[valid])
    assert ok.all()
    assert np.abs(back - rays[valid]).max(initial=0.0) < 1e-9
