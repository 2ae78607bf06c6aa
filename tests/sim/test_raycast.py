"""SceneRaycaster: exact hits on analytic boxes, id mapping, misses, chunking, precision."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.sim import geometry
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import Material, Scene, SceneObject

ROOM_LO = np.array([-4.0, -3.0, 0.0])
ROOM_HI = np.array([4.0, 3.0, 3.0])


def _scene(shift: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Scene:
    s = np.asarray(shift)
    m = Material("m")
    room_v, room_f = geometry.flip(geometry.box((0.0, 0.0, 1.5), (8.0, 6.0, 3.0)))
    box_v, box_f = geometry.box((2.0, 1.0, 0.5), (0.6, 0.8, 1.0))
    return Scene(
        "rc",
        (
            SceneObject(7, "room", "wall", room_v + s, room_f, m, 20.0),
            SceneObject(3, "box", "cabinet", box_v + s, box_f, m, 20.0),
        ),
    )


def _room_range(origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Analytic distance from inside the room to its walls along unit ``dirs``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dirs > 0, (ROOM_HI - origins) / dirs, (ROOM_LO - origins) / dirs)
    return np.min(np.where(dirs != 0, t, np.inf), axis=1)


def _random_dirs(n: int, seed: int = 0) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_hits_on_room_walls_are_exact_and_labelled() -> None:
    rc = SceneRaycaster(_scene())
    origin = np.array([-1.0, -1.0, 1.2])  # the cabinet is behind +x +y
    dirs = _random_dirs(5000)
    hits = rc.cast(origin, dirs)
    on_room = hits.instance_id == 7
    assert set(np.unique(hits.instance_id)) == {3, 7}
    assert hits.hit.all() and hits.range_m.dtype == np.float64
    expected = _room_range(np.broadcast_to(origin, dirs.shape), dirs)
    np.testing.assert_allclose(hits.range_m[on_room], expected[on_room], rtol=1e-12, atol=1e-12)
    # The cabinet is in front of the wall wherever it is hit.
    assert np.all(hits.range_m[~on_room] < expected[~on_room])
    np.testing.assert_allclose(hits.point, origin + dirs * hits.range_m[:, None], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(hits.normal, axis=1), 1.0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", hits.normal, dirs) <= 0)
    assert hits.triangle_id.min() >= 0 and hits.triangle_id.max() < 12


def test_box_normals_face_the_ray_from_outside() -> None:
    rc = SceneRaycaster(_scene())
    origins = np.array([[0.0, 1.0, 0.5], [2.0, -1.0, 0.5], [2.0, 1.0, 2.5]])
    targets = np.array([2.0, 1.0, 0.5])
    hits = rc.cast(origins, targets - origins)
    assert np.all(hits.instance_id == 3)
    np.testing.assert_allclose(hits.range_m, [1.7, 1.6, 1.5], atol=1e-12)
    np.testing.assert_allclose(hits.normal, [[-1, 0, 0], [0, -1, 0], [0, 0, 1]], atol=1e-12)


def test_misses_and_zero_directions() -> None:
    rc = SceneRaycaster(_scene())
    origins = np.array([[10.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    dirs = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    hits = rc.cast(origins, dirs)
    assert not hits.hit.any()
    assert np.all(np.isinf(hits.range_m)) and np.all(hits.triangle_id == -1)
    assert np.all(np.isnan(hits.point)) and np.all(hits.normal == 0)


def test_chunking_and_broadcast_origin_give_identical_hits() -> None:
    scene = _scene()
    dirs = _random_dirs(1000, seed=1)
    origin = np.array([0.5, -0.3, 1.0])
    a = SceneRaycaster(scene).cast(origin, dirs)
    b = SceneRaycaster(scene, chunk_rays=97).cast(np.tile(origin, (1000, 1)), dirs)
    for name in ("range_m", "instance_id", "triangle_id", "normal", "point"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_precision_far_from_the_map_origin() -> None:
    # 10 km from the origin float32 resolves ~1 mm; the shift and the float64 refinement keep
    # ranges exact, without refinement Embree's float32 error stays ~1e-6 relative.
    shift = (1.0e4, -2.0e4, 50.0)
    scene = _scene(shift)
    origin = np.array([-1.0, -1.0, 1.2]) + shift
    dirs = _random_dirs(2000, seed=2)
    expected = _room_range(np.broadcast_to(origin - shift, dirs.shape), dirs)
    refined = SceneRaycaster(scene).cast(origin, dirs)
    raw = SceneRaycaster(scene, refine=False).cast(origin, dirs)
    room = refined.instance_id == 7
    np.testing.assert_allclose(refined.range_m[room], expected[room], rtol=1e-9)
    rel = np.abs(raw.range_m[room] - expected[room]) / expected[room]
    assert rel.max() < 1e-5


def test_visible() -> None:
    rc = SceneRaycaster(_scene())
    eye = np.array([0.0, 1.0, 0.5])
    targets = np.array([[3.0, 1.0, 0.5], [4.0, 1.0, 0.5], [4.0, -2.0, 1.0], [1.7, 1.0, 0.5]])
    # behind the cabinet; a wall point (on the surface itself); a free wall point; the
    # cabinet's own face
    assert rc.visible(eye, targets).tolist() == [False, False, True, True]


def test_input_shapes_are_checked() -> None:
    rc = SceneRaycaster(_scene())
    with pytest.raises(InputError, match="directions"):
        rc.cast(np.zeros(3), np.zeros((4, 2)))
    with pytest.raises(InputError, match="same shape"):
        rc.cast(np.zeros((3, 3)), np.ones((4, 3)))
