"""Tiny scenes and truth helpers shared by the sensor tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import NDArray

from anomap.sim import geometry
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import AcousticSource, Material, Scene, SceneObject, SurfacePatch

ROOM_ID = 1
CABINET_ID = 2
#: Optical frame (x right, y down, z forward) looking along map +x, level.
R_MAP_CAM_PLUS_X = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def make_scene(**overrides: object) -> Scene:
    """A 8 × 6 × 3 m room (walls seen from inside) with one warm metal cabinet and a hot
    spot on the +x wall."""
    wall = Material("concrete", texture="concrete", emissivity=1.0, lidar_reflectivity=0.6)
    metal = Material(
        "metal",
        (0.7, 0.7, 0.75),
        texture="metal",
        emissivity=0.3,
        lidar_reflectivity=0.8,
        depth_dropout=0.0,
    )
    room = SceneObject(
        ROOM_ID, "room", "wall", *geometry.flip(geometry.box((0, 0, 1.5), (8, 6, 3))), wall, 20.0
    )
    cabinet = SceneObject(
        CABINET_ID,
        "cabinet",
        "cabinet",
        *geometry.box((2.0, 1.0, 0.5), (0.6, 0.8, 1.0)),
        metal,
        35.0,
    )
    kwargs: dict[str, object] = {
        "name": "test-room",
        "objects": (room, cabinet),
        "patches": (
            SurfacePatch(
                ROOM_ID, "disk", center=(4.0, -1.5, 1.5), radius_m=0.3, delta_t_c=15.0, label="hot"
            ),
        ),
        "sources": (AcousticSource((3.0, -1.0, 1.2), 80.0, label="leak"),),
        "reflected_temperature_c": 18.0,
    }
    kwargs.update(overrides)
    return Scene(**kwargs)  # type: ignore[arg-type]


def pose(R: NDArray[np.float64], t: tuple[float, float, float]) -> NDArray[np.float64]:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


@pytest.fixture(scope="session")
def scene() -> Scene:
    return make_scene()


@pytest.fixture(scope="session")
def raycaster(scene: Scene) -> SceneRaycaster:
    return SceneRaycaster(scene)


@pytest.fixture(scope="session")
def distance_to_object(
    scene: Scene,
) -> Callable[[NDArray[np.int32], NDArray[np.float64]], NDArray[np.float64]]:
    """(instance_id (N,), points (N, 3) map) -> unsigned distance (N,) of each point to the
    mesh of the object it is labelled with (Open3D compute_distance, one scene per object)."""
    import open3d as o3d

    per_object = {}
    for obj in scene.objects:
        rc = o3d.t.geometry.RaycastingScene()
        rc.add_triangles(
            o3d.core.Tensor.from_numpy(obj.vertices.astype(np.float32)),
            o3d.core.Tensor.from_numpy(obj.triangles.astype(np.uint32)),
        )
        per_object[obj.instance_id] = rc

    def dist(instance_id: NDArray[np.int32], points: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.full(len(points), np.inf)
        for iid, rc in per_object.items():
            sel = np.flatnonzero(instance_id == iid)
            if sel.size:
                q = o3d.core.Tensor.from_numpy(np.ascontiguousarray(points[sel], dtype=np.float32))
                out[sel] = rc.compute_distance(q).numpy()
        return out

    return dist
