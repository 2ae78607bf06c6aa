from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from anomap.core.records import TransformRecord, TransformsRecord
from anomap.core.tf import DEFAULT_TF_EXTRAPOLATION_NS, TfEdge, TfTree
from anomap.core.transforms import invert_T, make_T, rotation_angle_deg
from anomap.errors import CalibrationError, InputError

T0_NS = 1_700_000_000_000_000_000
S = 1_000_000_000


def T_xyz_yaw(x: float, y: float, z: float, yaw_deg: float) -> np.ndarray:
    return make_T(Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix(), np.array([x, y, z]))


T_BASE_CAM = make_T(
    Rotation.from_euler("xyz", [-90, 0, -90], degrees=True).as_matrix(), np.array([0.3, 0, 0.5])
)
T_MAP_ODOM = T_xyz_yaw(10.0, -5.0, 0.0, 30.0)


def odom_base(t_s: float) -> np.ndarray:
    """base_link in odom: 1 m/s along x and 10 deg/s of yaw."""
    return T_xyz_yaw(t_s, 0.0, 0.0, 10.0 * t_s)


def robot_tree(extrapolation_ns: int = DEFAULT_TF_EXTRAPOLATION_NS) -> TfTree:
    records: list[TransformRecord | TransformsRecord] = [
        TransformRecord(T0_NS, "map", "odom", T_MAP_ODOM, static=True),
        TransformsRecord(
            T0_NS,
            (
                TransformRecord(T0_NS, "/base_link", "/camera_optical", T_BASE_CAM, static=True),
                TransformRecord(T0_NS, "base_link", "os_sensor", T_xyz_yaw(0, 0, 0.8, 180), True),
            ),
        ),
    ]
    records += [
        TransformRecord(T0_NS + i * S // 10, "odom", "base_link", odom_base(i / 10))
        for i in range(11)
    ]
    return TfTree.from_records(records, extrapolation_ns=extrapolation_ns)


def test_lookup_composes_through_the_tree() -> None:
    tree = robot_tree()
    T = tree.lookup("map", "camera_optical", T0_NS + S // 2)
    expected = T_MAP_ODOM @ odom_base(0.5) @ T_BASE_CAM
    assert np.allclose(T, expected, atol=1e-12)
    # The other way round is the inverse; sibling frames go up and down again.
    T_cam_map = tree.lookup("camera_optical", "/map", T0_NS + S // 2)
    assert np.allclose(T_cam_map, invert_T(expected), atol=1e-12)
    T_cam_lidar = tree.lookup("camera_optical", "os_sensor", T0_NS)
    assert np.allclose(T_cam_lidar, invert_T(T_BASE_CAM) @ T_xyz_yaw(0, 0, 0.8, 180), atol=1e-12)
    assert np.array_equal(tree.lookup("odom", "odom"), np.eye(4))


def test_dynamic_edge_is_interpolated() -> None:
    tree = robot_tree()
    stamps = T0_NS + np.array([0.05, 0.123456, 0.95]) * S
    T, ok = tree.lookup_many("odom", "base_link", stamps.astype(np.int64))
    assert ok.all()
    for Ti, t in zip(T, [0.05, 0.123456, 0.95], strict=True):
        # Constant velocity between samples, so linear + SLERP is exact.
        assert np.allclose(Ti, odom_base(t), atol=1e-9)


def test_extrapolation_tolerance_clamps_then_fails() -> None:
    tree = robot_tree(extrapolation_ns=S // 20)
    last = T0_NS + S
    assert np.allclose(tree.lookup("odom", "base_link", last + S // 25), odom_base(1.0))
    with pytest.raises(CalibrationError, match="samples from"):
        tree.lookup("odom", "base_link", last + S // 5)
    T, ok = tree.lookup_many("map", "camera_optical", np.array([T0_NS - S, T0_NS, last + S]))
    assert ok.tolist() == [False, True, False]
    assert np.isnan(T[0]).all() and np.isfinite(T[1]).all()


def test_max_gap() -> None:
    tree = TfTree(max_gap_ns=S)
    tree.add_transform("odom", "base_link", odom_base(0), stamp_ns=0, static=False)
    tree.add_transform("odom", "base_link", odom_base(5), stamp_ns=5 * S, static=False)
    with pytest.raises(CalibrationError, match="max gap"):
        tree.lookup("odom", "base_link", 2 * S)
    assert np.allclose(tree.lookup("odom", "base_link", 5 * S), odom_base(5))


def test_latest_common_stamp_when_none() -> None:
    tree = robot_tree()
    assert tree.latest_common_stamp_ns("map", "camera_optical") == T0_NS + S
    assert tree.latest_common_stamp_ns("base_link", "camera_optical") is None
    assert np.allclose(tree.lookup("map", "base_link"), T_MAP_ODOM @ odom_base(1.0), atol=1e-12)


def test_disconnected_frames_name_the_trees() -> None:
    tree = robot_tree()
    tree.add_transform("thermal_link", "thermal_optical", np.eye(4))
    with pytest.raises(CalibrationError) as info:
        tree.lookup("map", "thermal_optical", T0_NS)
    msg = str(info.value)
    assert "'thermal_optical'" in msg and "'map'" in msg
    assert "rooted at 'map'" in msg and "rooted at 'thermal_link'" in msg
    assert "/tf_static" in msg and "rig" in msg
    assert not tree.can_transform("map", "thermal_optical")
    assert tree.can_transform("map", "os_sensor")
    with pytest.raises(CalibrationError, match="not in the tf tree"):
        tree.lookup("map", "acoustic_optical")


def test_frames_edges_and_trees() -> None:
    tree = robot_tree()
    assert tree.frames() == ["base_link", "camera_optical", "map", "odom", "os_sensor"]
    edges = {(e.parent_frame, e.child_frame): e for e in tree.edges()}
    assert set(edges) == {
        ("map", "odom"),
        ("odom", "base_link"),
        ("base_link", "camera_optical"),
        ("base_link", "os_sensor"),
    }
    assert edges["odom", "base_link"] == TfEdge("odom", "base_link", False, 11, T0_NS, T0_NS + S)
    assert edges["map", "odom"].static
    assert list(tree.trees()) == ["map"]


def test_out_of_order_duplicates_and_growth() -> None:
    tree = TfTree()
    n = 1000  # beyond the initial buffer capacity
    order = np.random.default_rng(0).permutation(n)
    for i in order:
        tree.add_transform(
            "odom", "base_link", odom_base(i / 100), stamp_ns=int(i) * S // 100, static=False
        )
    # A repeated stamp keeps the message read last.
    tree.add_transform("odom", "base_link", odom_base(99.0), stamp_ns=500 * S // 100, static=False)
    (edge,) = tree.edges()
    assert (edge.count, edge.first_stamp_ns, edge.last_stamp_ns) == (n, 0, (n - 1) * S // 100)
    assert np.allclose(tree.lookup("odom", "base_link", 300 * S // 100), odom_base(3.0))
    assert np.allclose(tree.lookup("odom", "base_link", 500 * S // 100), odom_base(99.0))


def test_history_window_bounds_memory() -> None:
    tree = TfTree(history_ns=10 * S)
    for i in range(5000):
        tree.add_transform(
            "odom", "base_link", odom_base(i / 10), stamp_ns=i * S // 10, static=False
        )
    (edge,) = tree.edges()
    assert edge.last_stamp_ns == 4999 * S // 10
    assert edge.count < 1000  # ~100 kept in the window, at most twice the buffer
    assert edge.last_stamp_ns - edge.first_stamp_ns >= 10 * S
    with pytest.raises(CalibrationError):
        tree.lookup("odom", "base_link", 0)


def test_reverse_record_and_static_override() -> None:
    tree = TfTree()
    T = T_xyz_yaw(1, 2, 3, 40)
    tree.add_transform("base_link", "cam", T)
    tree.add_transform("cam", "base_link", invert_T(T_xyz_yaw(1, 2, 3, 50)))  # reversed pair
    assert len(tree.edges()) == 1
    got = tree.lookup("base_link", "cam")
    assert rotation_angle_deg(got[:3, :3]) == pytest.approx(50.0)
    with pytest.raises(CalibrationError, match="two sources"):
        tree.add_transform("base_link", "cam", T, stamp_ns=5, static=False)


def test_bad_records() -> None:
    tree = TfTree()
    with pytest.raises(CalibrationError):
        tree.add_transform("a", "/a", np.eye(4))
    with pytest.raises(InputError):
        tree.add_transform("", "a", np.eye(4))
    with pytest.raises(InputError):
        tree.add_transform("a", "b", np.full((4, 4), np.nan))
    with pytest.raises(InputError):
        TfTree(extrapolation_ns=-1)
