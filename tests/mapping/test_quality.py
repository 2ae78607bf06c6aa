"""Map quality without ground truth (Charron et al., Sec. 5.5.1): surface thickness of the largest
planes and CloudCompare's surface density, on synthetic rooms of known noise and the real
garage crop."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from anomap.errors import InputError
from anomap.io.pointcloud import read_point_cloud
from anomap.mapping.quality import (
    QualityConfig,
    SurfaceThickness,
    map_quality,
    surface_density,
    surface_thickness,
)


def _box_room(
    *, noise_m: float, spacing_m: float = 0.05, drift_m: float = 0.0, seed: int = 0
) -> np.ndarray:
    """Floor, ceiling and four walls of a 6 x 4 x 3 m room on a jittered grid; every surface
    noisy by ``noise_m`` along its normal. ``drift_m``: every surface is seen twice, the second
    time offset by ``drift_m`` along its normal, as in a map whose trajectory drifted between
    two passes."""
    rng = np.random.default_rng(seed)
    size = np.array([6.0, 4.0, 3.0])
    points = []
    for axis in range(3):
        u_axis, v_axis = [a for a in range(3) if a != axis]
        u = np.arange(0, size[u_axis], spacing_m)
        v = np.arange(0, size[v_axis], spacing_m)
        uu, vv = (g.ravel() for g in np.meshgrid(u, v))
        for side in (0.0, size[axis]):
            p = np.zeros((uu.size, 3))
            p[:, u_axis] = uu + rng.uniform(0, spacing_m, uu.size)
            p[:, v_axis] = vv + rng.uniform(0, spacing_m, vv.size)
            p[:, axis] = side + rng.normal(scale=noise_m, size=uu.size)
            points.append(p)
            if drift_m:
                again = p.copy()
                again[:, axis] += drift_m + rng.normal(scale=noise_m, size=uu.size)
                points.append(again)
    return np.concatenate(points)


SIGMA = 0.005


@pytest.fixture(scope="module")
def room() -> np.ndarray:
    return _box_room(noise_m=SIGMA)


@pytest.fixture(scope="module")
def clean(room: np.ndarray) -> SurfaceThickness:
    return surface_thickness(room)


def test_thickness_of_a_room_with_known_noise(clean: SurfaceThickness) -> None:
    sigma = SIGMA
    result = clean
    # the six surfaces of the room, each horizontal or vertical
    assert len(result.planes) == 6
    kinds = sorted(p.orientation for p in result.planes)
    assert kinds == ["horizontal"] * 2 + ["vertical"] * 4
    # mean |d| of Gaussian noise is sigma * sqrt(2 / pi); the RMS is sigma
    assert result.mean_m == pytest.approx(sigma * np.sqrt(2 / np.pi), rel=0.05)
    assert result.rms_m == pytest.approx(sigma, rel=0.05)
    assert result.p50_m < result.p90_m < result.p95_m
    for plane in result.planes:
        assert plane.points > 3000
        assert plane.mean_m == pytest.approx(sigma * np.sqrt(2 / np.pi), rel=0.1)


def test_drift_makes_surfaces_thicker(clean: SurfaceThickness) -> None:
    drifted = surface_thickness(_box_room(noise_m=SIGMA, drift_m=0.04)).mean_m
    # two passes 4 cm apart: every point is about 2 cm off the fitted mid plane
    assert drifted == pytest.approx(0.02, rel=0.15)
    assert drifted > 3 * clean.mean_m


def test_objects_on_a_surface_do_not_thicken_it(room: np.ndarray) -> None:
    rng = np.random.default_rng(1)
    # three 1 x 1 x 0.5 m crates on the floor: their sides rise through the floor's 15 cm band
    sides = []
    for x0 in (1.0, 2.5, 4.0):
        for fixed, axis in ((x0, 0), (x0 + 1.0, 0), (1.0, 1), (2.0, 1)):
            side = rng.uniform([x0, 1.0, 0.0], [x0 + 1.0, 2.0, 0.5], (200, 3))
            side[:, axis] = fixed
            sides.append(side)
    result = surface_thickness(np.concatenate([room, *sides]))
    assert result.mean_m == pytest.approx(SIGMA * np.sqrt(2 / np.pi), rel=0.1)


def test_density_is_cloudcompare_count_over_pi_r2() -> None:
    # a 1 cm grid: 81 grid points lie within 5 cm of an inner one (Gauss' circle problem, r=5)
    u, v = np.meshgrid(np.arange(0, 1, 0.01), np.arange(0, 1, 0.01))
    plane = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)
    result = surface_density(plane, radius_m=0.05 + 1e-9)
    assert result.median_pt_cm2 == pytest.approx(81 / (np.pi * 25))
    assert result.p05_pt_cm2 < result.median_pt_cm2  # the edges have fewer neighbours
    assert result.queries == plane.shape[0]
    sub = surface_density(plane, radius_m=0.05 + 1e-9, max_queries=500)
    assert sub.queries == 500
    assert sub.median_pt_cm2 == pytest.approx(result.median_pt_cm2)


def test_map_quality_of_the_real_garage_crop(shared_data: Path) -> None:
    cloud = read_point_cloud(
        shared_data / "labeling" / "beam_parking_garage" / "column_occlusion.pcd"
    )
    quality = map_quality(cloud.positions)
    data = json.loads(json.dumps(quality.to_json()))
    # measured: 2.7 cm mean thickness over 5 vertical planes, 1.6 pt/cm^2 (Charron et al., Table 7,
    # reports 3.6-4.2 cm and 0.49-0.54 pt/cm^2 for its whole garage map)
    thickness = data["surface_thickness"]
    assert 0.005 < thickness["mean_m"] < 0.05
    assert len(thickness["planes"]) >= 3
    assert all(p["orientation"] in ("horizontal", "vertical") for p in thickness["planes"])
    assert 0.5 < data["surface_density"]["mean_pt_cm2"] < 5
    assert data["points"] == len(cloud)


def test_no_planes_and_bad_settings_say_what_to_do() -> None:
    blob = np.random.default_rng(0).normal(size=(3000, 3))
    with pytest.raises(InputError, match="no horizontal or vertical plane"):
        surface_thickness(blob, min_plane_points=1000)
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        map_quality(np.zeros((10, 2)))
    with pytest.raises(ValidationError):
        QualityConfig(plane=3)  # type: ignore[call-arg]
