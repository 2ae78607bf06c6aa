"""TUM trajectories: exact stamps, poses through quaternions, one test per bad line."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from anomap.core.trajectory import Trajectory
from anomap.errors import DataQualityWarning, FormatError, InputError
from anomap.io.trajectory import read_tum, write_tum


def _trajectory(n: int, *, seed: int = 0) -> Trajectory:
    rng = np.random.default_rng(seed)
    stamps = 1_700_000_000_000_000_000 + np.cumsum(rng.integers(1, 10**8, n))
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    T[:, :3, 3] = rng.normal(scale=100, size=(n, 3))
    return Trajectory(stamps, T, frame_id="map", child_frame="base_link")


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "t.tum"
    path.write_text(text)
    return path


def test_round_trip(tmp_path: Path) -> None:
    traj = _trajectory(200)
    back = read_tum(write_tum(tmp_path / "t.tum", traj))
    assert back.stamps_ns.dtype == np.int64
    assert np.array_equal(back.stamps_ns, traj.stamps_ns)
    assert np.array_equal(back.T_ref_body[:, :3, 3], traj.T_ref_body[:, :3, 3])
    np.testing.assert_allclose(back.T_ref_body, traj.T_ref_body, atol=1e-12)
    assert (back.frame_id, back.child_frame) == ("map", "base_link")


def test_empty_round_trip(tmp_path: Path) -> None:
    traj = Trajectory(np.zeros(0, np.int64), np.zeros((0, 4, 4)))
    back = read_tum(write_tum(tmp_path / "e.tum", traj))
    assert len(back) == 0 and back.T_ref_body.shape == (0, 4, 4)


def test_line_layout(tmp_path: Path) -> None:
    T = np.eye(4)
    T[:3, 3] = [1.5, -2.0, 0.25]
    traj = Trajectory(
        np.array([1_305_031_102_175_304_000, 1_305_031_102_200_000_001]), np.stack([T, T])
    )
    path = write_tum(tmp_path / "t.tum", traj)
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    assert lines[0] == "1305031102.175304000 1.5 -2.0 0.25 0.0 0.0 0.0 1.0"
    assert lines[1].startswith("1305031102.200000001 ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.tum"]


def test_negative_and_small_stamps(tmp_path: Path) -> None:
    stamps = np.array([-1_500_000_000, -1, 0, 7])
    traj = Trajectory(stamps, np.tile(np.eye(4), (4, 1, 1)))
    path = write_tum(tmp_path / "n.tum", traj)
    assert path.read_text().splitlines()[2].startswith("-1.500000000 ")
    assert np.array_equal(read_tum(path).stamps_ns, stamps)


def test_written_quaternions_have_non_negative_w(tmp_path: Path) -> None:
    path = write_tum(tmp_path / "q.tum", _trajectory(50, seed=3))
    qw = np.loadtxt(path)[:, 7]
    assert (qw >= 0).all()


def test_reads_tum_benchmark_style_file(tmp_path: Path) -> None:
    text = (
        "# ground truth trajectory\n# file: 'rgbd_dataset_freiburg1_xyz.bag'\n"
        "# timestamp tx ty tz qx qy qz qw\n\n"
        "1305031098.6659 1.3563 0.6305 1.6380 0.6132 0.5962 -0.3311 -0.3986\n"
        "  1305031098.6758\t1.3543 0.6306 1.6360 0.6129 0.5966 -0.3316 -0.3980  \n"
        "1.3050310987e9 1.3 0.6 1.6 0 0 0 1\n"
    )
    traj = read_tum(_write(tmp_path, text), frame_id="world", child_frame="kinect")
    assert np.array_equal(
        traj.stamps_ns,
        [1_305_031_098_665_900_000, 1_305_031_098_675_800_000, 1_305_031_098_700_000_000],
    )
    assert traj.frame_id == "world" and traj.child_frame == "kinect"
    q = np.array([0.6132, 0.5962, -0.3311, -0.3986])
    expected = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
    np.testing.assert_allclose(traj.T_ref_body[0, :3, :3], expected, atol=1e-12)
    np.testing.assert_allclose(traj.T_ref_body[0, :3, 3], [1.3563, 0.6305, 1.6380])
    assert np.array_equal(traj.T_ref_body[:, 3], np.tile([0, 0, 0, 1.0], (3, 1)))


def test_sub_nanosecond_digits_round(tmp_path: Path) -> None:
    traj = read_tum(_write(tmp_path, "10.0000000016 0 0 0 0 0 0 1\n"))
    assert traj.stamps_ns[0] == 10_000_000_002


def test_slightly_off_quaternion_is_normalised_quietly(tmp_path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        traj = read_tum(_write(tmp_path, "1 0 0 0 0 0 0 1.00001\n"))
    np.testing.assert_allclose(traj.T_ref_body[0], np.eye(4), atol=1e-15)


def test_off_unit_quaternion_warns_with_line(tmp_path: Path) -> None:
    text = "# header\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 2\n"
    with pytest.warns(DataQualityWarning, match="1 quaternions.*line 3"):
        traj = read_tum(_write(tmp_path, text))
    np.testing.assert_allclose(traj.T_ref_body[1], np.eye(4), atol=1e-15)


# --- bad input: one test each -------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        read_tum(tmp_path / "none.tum")


def test_folder_instead_of_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="folder"):
        read_tum(tmp_path)


def test_binary_file(tmp_path: Path) -> None:
    path = tmp_path / "b.tum"
    path.write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(FormatError, match="as text"):
        read_tum(path)


def test_wrong_number_of_values(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="line 2: 7 values"):
        read_tum(_write(tmp_path, "1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n"))


def test_not_a_number(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="line 1: not a number"):
        read_tum(_write(tmp_path, "1 0 0 zero 0 0 0 1\n"))


def test_bad_timestamp(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="line 1: not a number"):
        read_tum(_write(tmp_path, "12:00 0 0 0 0 0 0 1\n"))


def test_nan_timestamp(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="line 1: not a number"):
        read_tum(_write(tmp_path, "nan 0 0 0 0 0 0 1\n"))


def test_nan_pose(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="line 2: NaN"):
        read_tum(_write(tmp_path, "1 0 0 0 0 0 0 1\n2 nan 0 0 0 0 0 1\n"))


def test_zero_quaternion(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="line 1: the quaternion is all zeros"):
        read_tum(_write(tmp_path, "1 0 0 0 0 0 0 0\n"))


def test_stamps_out_of_order(tmp_path: Path) -> None:
    text = "1 0 0 0 0 0 0 1\n# gap\n3 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n"
    with pytest.raises(FormatError, match="line 4: stamp 2000000000 ns does not come after line 3"):
        read_tum(_write(tmp_path, text))


def test_duplicate_stamps(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="line 2"):
        read_tum(_write(tmp_path, "1 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n"))


def test_write_into_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        write_tum(tmp_path / "no" / "t.tum", _trajectory(2))
