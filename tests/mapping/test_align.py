"""Alignment between inspections: a synthetic room with a third of it changed, the real
depth-camera captures pairwise, the real garage LiDAR crop against a cropped copy of itself,
and clouds of different sites refused."""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

from anomap.core.pointcloud import PointCloud
from anomap.core.transforms import make_T
from anomap.errors import AlignmentError, InputError
from anomap.io.pointcloud import read_point_cloud
from anomap.mapping.align import (
    AlignConfig,
    align_clouds,
    alignment_error,
    dbscan_inliers,
    default_voxel_size,
)

# --- a synthetic room, sampled from Open3D meshes ----------------------------------------------


def _rect(corner: Any, u: Any, v: Any) -> Any:
    import open3d as o3d

    c, u, v = (np.asarray(x, dtype=float) for x in (corner, u, v))
    mesh = o3d.geometry.TriangleMesh()
    mesh.vertices = o3d.utility.Vector3dVector([c, c + u, c + u + v, c + v])
    mesh.triangles = o3d.utility.Vector3iVector([[0, 1, 2], [0, 2, 3]])
    return mesh


def _box(size: tuple[float, float, float], center: tuple[float, float, float], yaw: float) -> Any:
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh.create_box(*size)
    mesh.translate(-np.asarray(size) / 2)
    mesh.rotate(Rotation.from_euler("z", yaw, degrees=True).as_matrix(), center=(0, 0, 0))
    return mesh.translate(center)


def _cylinder(radius: float, height: float, center: tuple[float, float, float], axis: str) -> Any:
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh.create_cylinder(radius, height, resolution=48, split=4)
    if axis == "x":
        mesh.rotate(Rotation.from_euler("y", 90, degrees=True).as_matrix(), center=(0, 0, 0))
    return mesh.translate(center)


def sample_mesh(mesh: Any, density_m2: float, rng: np.random.Generator, noise_m: float) -> Any:
    """Points uniformly on a triangle mesh (area-weighted), with Gaussian noise: (N, 3)."""
    v, t = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    n = rng.poisson(area.sum() * density_m2)
    tri = rng.choice(len(t), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    flip = r1 + r2 > 1
    r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
    p = a[tri] + r1[:, None] * (b[tri] - a[tri]) + r2[:, None] * (c[tri] - a[tri])
    return p + rng.normal(scale=noise_m, size=p.shape)


H = 2.6  # room height


def _shell() -> list[Any]:
    """Floor and three walls (one partial) of a 6 m x 5 m room, no ceiling (a partial scan)."""
    return [
        _rect((0, 0, 0), (6, 0, 0), (0, 5, 0)),
        _rect((0, 0, 0), (0, 5, 0), (0, 0, H)),
        _rect((0, 0, 0), (6, 0, 0), (0, 0, H)),
        _rect((6, 0, 0), (0, 2, 0), (0, 0, H)),
    ]


def _objects() -> dict[str, Any]:
    return {
        "shelf1": _box((1.0, 0.5, 1.8), (1.0, 0.6, 0.9), 0),
        "shelf2": _box((1.0, 0.5, 1.8), (2.3, 0.6, 0.9), 0),
        "cabinet": _box((0.6, 1.6, 1.9), (0.4, 3.5, 0.95), 0),
        "column": _cylinder(0.25, H, (4.0, 3.0, H / 2), "z"),
        "pipe": _cylinder(0.1, 5.0, (3.0, 0.3, 2.3), "x"),
        "table": _box((1.5, 0.9, 0.75), (4.5, 1.2, 0.375), 25),
        "drum": _cylinder(0.3, 0.9, (2.0, 3.5, 0.45), "z"),
        "crate": _box((0.8, 0.8, 0.8), (5.2, 4.2, 0.4), -15),
        "duct": _box((0.4, 3.0, 0.3), (5.6, 2.5, 2.3), 0),
        "bench": _box((2.0, 0.4, 0.45), (3.0, 4.6, 0.225), 0),
    }


#: Between inspection A and B: two objects removed, five moved (yaw about their centre, then a
#: translation), two added.
REMOVED = ("shelf1", "cabinet")
MOVED = {
    "shelf2": (0.0, (0.9, 1.6, 0.0)),
    "table": (40.0, (-0.8, 1.5, 0.0)),
    "drum": (0.0, (2.5, -1.2, 0.0)),
    "crate": (20.0, (-1.2, -0.8, 0.0)),
    "bench": (-30.0, (1.0, -1.4, 0.0)),
}


def _added() -> dict[str, Any]:
    return {
        "newcrate": _box((1.0, 1.0, 1.2), (3.2, 2.2, 0.6), 30),
        "newshelf": _box((0.5, 1.2, 1.8), (1.5, 2.4, 0.9), 10),
    }


@dataclass(frozen=True)
class RoomPair:
    """Inspection A (target, its own frame) and B (source, in frame b: ``p_b = T_b_a @ p_a``)."""

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    T_b_a: NDArray[np.float64]
    changed_a: float  # share of A's points on objects removed or moved since
    changed_b: float  # share of B's points on objects moved or added since


def room_inspections(
    *,
    seed: int = 0,
    density_m2: float = 500.0,
    noise_m: float = 0.003,
    outlier_fraction: float = 0.0,
    T_b_a: NDArray[np.float64] | None = None,
) -> RoomPair:
    """Two inspections of one room, a third of its surface changed, independently sampled."""
    if T_b_a is None:
        axis = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
        T_b_a = make_T(
            Rotation.from_rotvec(np.deg2rad(6.0) * axis).as_matrix(), [0.35, -0.25, 0.12]
        )
    rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed + 1)
    objects = _objects()
    later = {k: m for k, m in objects.items() if k not in REMOVED}
    for name, (yaw, shift) in MOVED.items():
        mesh = copy.deepcopy(objects[name])
        mesh.rotate(Rotation.from_euler("z", yaw, degrees=True).as_matrix(), mesh.get_center())
        later[name] = mesh.translate(shift)
    later.update(_added())

    def inspect(
        meshes: dict[str, Any], changed: set[str], rng: np.random.Generator
    ) -> tuple[NDArray[np.float64], float]:
        parts = [sample_mesh(m, density_m2, rng, noise_m) for m in _shell()]
        n_static = sum(len(p) for p in parts)
        moved = [sample_mesh(m, density_m2, rng, noise_m) for k, m in meshes.items()]
        n_changed = sum(len(p) for k, p in zip(meshes, moved, strict=True) if k in changed)
        points = np.concatenate(parts + moved)
        if outlier_fraction:
            lo, hi = points.min(axis=0) - 0.5, points.max(axis=0) + 0.5
            stray = rng.uniform(lo, hi, (int(outlier_fraction * len(points)), 3))
            points = np.concatenate([points, stray])
        return points, n_changed / (n_static + sum(len(p) for p in moved))

    a, changed_a = inspect(objects, set(REMOVED) | set(MOVED), rng_a)
    b_in_a, changed_b = inspect(later, set(MOVED) | set(_added()), rng_b)
    b = b_in_a @ T_b_a[:3, :3].T + T_b_a[:3, 3]
    return RoomPair(a, b, T_b_a, changed_a, changed_b)


def other_site(*, seed: int = 5, density_m2: float = 300.0) -> NDArray[np.float64]:
    """A 10 m x 2 m corridor with six pillars: a different place than the room."""
    rng = np.random.default_rng(seed)
    meshes = [
        _rect((0, 0, 0), (10, 0, 0), (0, 2, 0)),
        _rect((0, 0, 0), (10, 0, 0), (0, 0, 3)),
        _rect((0, 2, 0), (10, 0, 0), (0, 0, 3)),
    ] + [_cylinder(0.2, 3.0, (1.5 + 1.6 * k, 1.0 + 0.5 * (-1) ** k, 1.5), "z") for k in range(6)]
    return np.concatenate([sample_mesh(m, density_m2, rng, 0.003) for m in meshes])


@pytest.fixture(scope="module")
def room() -> RoomPair:
    return room_inspections(outlier_fraction=0.01)


# --- the synthetic goal ---------------------------------------------------------------------------


def test_room_with_a_third_changed_aligns_within_1cm_and_0_2deg(room: RoomPair) -> None:
    # the scene really changed by 30% or more, in both directions
    assert room.changed_a >= 0.30 and room.changed_b >= 0.30
    result = align_clouds(PointCloud(room.b), PointCloud(room.a))
    dt, dr = alignment_error(result.T_target_source, np.linalg.inv(room.T_b_a))
    assert dt <= 0.01
    assert dr <= 0.2
    # the changed third shows in the fitness but not in the agreement where both overlap
    assert 0.5 < result.fitness < 0.9
    assert result.agreement >= 0.85
    # the 1% stray points were dropped as DBSCAN noise, on both sides
    assert result.source_outliers > 0 and result.target_outliers > 0
    assert result.coarse == "fpfh_ransac"
    assert json.loads(json.dumps(result.to_json()))["fitness"] == result.fitness


def test_initial_guess_replaces_the_coarse_step(room: RoomPair) -> None:
    guess = np.linalg.inv(room.T_b_a) @ make_T(
        Rotation.from_euler("z", 1.0, degrees=True).as_matrix(), [0.03, -0.02, 0.0]
    )
    result = align_clouds(PointCloud(room.b), PointCloud(room.a), T_target_source_init=guess)
    assert result.coarse == "none"
    dt, dr = alignment_error(result.T_target_source, np.linalg.inv(room.T_b_a))
    assert dt <= 0.01 and dr <= 0.2


def test_clouds_of_different_sites_are_refused(room: RoomPair) -> None:
    with pytest.raises(AlignmentError, match=r"do not align trustworthily.*same site"):
        align_clouds(PointCloud(other_site()), PointCloud(room.a))


def test_dbscan_drops_noise_and_small_fragments() -> None:
    rng = np.random.default_rng(0)
    u, v = np.meshgrid(np.arange(0, 1, 0.01), np.arange(0, 1, 0.01))
    plane = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)
    fragment = plane[:20] + np.array([5.0, 5.0, 0.0])  # 20 dense points far away
    stray = rng.uniform(-3, 3, (50, 3)) + np.array([0.0, 0.0, 5.0])
    points = np.concatenate([plane, fragment, stray])
    keep = dbscan_inliers(points, eps_m=0.03, min_points=5, min_cluster_fraction=0.01)
    assert keep[: len(plane)].all()
    assert not keep[len(plane) :].any()


def test_default_voxel_follows_the_scale_of_the_clouds(room: RoomPair) -> None:
    voxel = default_voxel_size(room.a, room.b)
    assert 0.05 < voxel < 0.3
    assert default_voxel_size(room.a * 10, room.b * 10) == pytest.approx(10 * voxel, rel=0.2)


def test_bad_inputs_say_what_to_do() -> None:
    few = PointCloud(np.zeros((5, 3)))
    with pytest.raises(InputError, match="at least"):
        align_clouds(few, few)
    with pytest.raises(ValidationError):
        AlignConfig(voxel=0.1)  # type: ignore[call-arg]
    with pytest.raises(ValidationError):
        AlignConfig(icp_kernel="welsch")  # type: ignore[arg-type]


# --- real data ------------------------------------------------------------------------------------


def test_real_depth_captures_align_pairwise_and_close_the_loop(shared_data: Path) -> None:
    folder = shared_data / "pointclouds" / "pcl_pairwise"
    c1, c2, c3 = (read_point_cloud(folder / f"capture000{i}.pcd") for i in (1, 2, 3))
    # two ICP levels instead of three keep the test short (finest grid 2.4 cm, not 1.2 cm)
    config = AlignConfig(icp_voxel_factors=(1.0, 0.5), icp_max_iterations=(50, 30))
    r12 = align_clouds(c2, c1, config=config)
    r23 = align_clouds(c3, c2, config=config)
    r13 = align_clouds(c3, c1, config=config)
    for r in (r12, r23, r13):
        # measured: fitness 0.75-0.98, agreement 0.94-0.98, inlier RMSE 1.7-1.9 cm
        assert r.fitness > 0.7
        assert r.agreement > 0.85
        assert r.inlier_rmse_m < 0.025
        assert 0.5 < r.rotation_deg < 10 and 0.05 < r.translation_m < 0.5
    # no ground truth: the direct 1->3 transform must match the chain 1->2->3
    dt, dr = alignment_error(r13.T_target_source, r12.T_target_source @ r23.T_target_source)
    assert dt < 0.03 and dr < 1.0


def test_real_garage_crop_against_a_moved_copy_with_30_percent_cropped(shared_data: Path) -> None:
    cloud = read_point_cloud(
        shared_data / "labeling" / "beam_parking_garage" / "column_occlusion.pcd"
    )
    p = cloud.positions
    rng = np.random.default_rng(0)
    # B: the crop without its first 30% along x, every point re-noised by 2 mm, moved
    kept = p[p[:, 0] > np.quantile(p[:, 0], 0.30)]
    kept = kept + rng.normal(scale=0.002, size=kept.shape)
    T_b_a = make_T(
        Rotation.from_euler("zyx", [8, 2, -1.5], degrees=True).as_matrix(), [0.4, -0.3, 0.1]
    )
    source = PointCloud(kept @ T_b_a[:3, :3].T + T_b_a[:3, 3])
    result = align_clouds(source, cloud)
    dt, dr = alignment_error(result.T_target_source, np.linalg.inv(T_b_a))
    assert dt <= 0.01 and dr <= 0.2
    assert result.fitness > 0.9  # all of B lies on A
    assert 0.55 < result.target_fitness < 0.85  # 70% of A is in B
