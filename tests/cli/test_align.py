"""`anomap align` end to end: two inspections of a room, outputs written, bad inputs refused
with one line and exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tests.cli.helpers import assert_one_line_error, run
from tests.mapping.test_align import RoomPair, other_site, room_inspections

from anomap.core.pointcloud import PointCloud
from anomap.io.pointcloud import read_point_cloud, write_point_cloud
from anomap.mapping.align import alignment_error


@pytest.fixture(scope="module")
def pair() -> RoomPair:
    return room_inspections(density_m2=300.0)


@pytest.fixture
def maps(tmp_path: Path, pair: RoomPair) -> tuple[Path, Path]:
    a, b = tmp_path / "a.ply", tmp_path / "b.pcd"
    write_point_cloud(a, PointCloud(pair.a))
    write_point_cloud(b, PointCloud(pair.b))
    return a, b


def test_align_prints_the_transform_and_writes_it(
    maps: tuple[Path, Path], pair: RoomPair, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, b = maps
    out, aligned = tmp_path / "T.txt", tmp_path / "b_in_a.ply"
    code, stdout, err = run(
        ["align", str(a), str(b), "--out", str(out), "--write-aligned", str(aligned)], capsys
    )
    assert code == 0, err
    assert "T_A_B" in stdout and "fitness" in stdout and "inlier RMSE" in stdout
    T_A_B = np.loadtxt(out)
    assert T_A_B.shape == (4, 4)
    dt, dr = alignment_error(T_A_B, np.linalg.inv(pair.T_b_a))
    assert dt <= 0.01 and dr <= 0.2
    moved = read_point_cloud(aligned).positions
    assert moved.shape == pair.b.shape
    assert moved == pytest.approx(pair.b @ T_A_B[:3, :3].T + T_A_B[:3, 3])
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_align_json_with_a_given_voxel(
    maps: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    a, b = maps
    code, stdout, err = run(["align", str(a), str(b), "--json", "--voxel", "0.15"], capsys)
    assert code == 0, err
    data = json.loads(stdout)
    assert np.asarray(data["T_A_B"]).shape == (4, 4)
    assert data["voxel_size_m"] == pytest.approx(0.15)
    assert data["config"]["voxel_size_m"] == pytest.approx(0.15)
    assert 0 < data["fitness"] <= 1 and data["inlier_rmse_m"] > 0


def test_align_refuses_maps_of_different_places(
    maps: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    elsewhere = tmp_path / "corridor.ply"
    write_point_cloud(elsewhere, PointCloud(other_site(density_m2=200.0)))
    out = tmp_path / "T.txt"
    code, _, err = run(["align", str(maps[0]), str(elsewhere), "--out", str(out)], capsys)
    assert_one_line_error(code, err, "do not align trustworthily")
    assert not out.exists()


def test_align_bad_inputs_get_one_line(
    maps: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, _ = maps
    code, _, err = run(["align", str(a), str(tmp_path / "missing.ply")], capsys)
    assert_one_line_error(code, err, "does not exist")
    xyz = tmp_path / "b.xyz"
    xyz.write_text("0 0 0\n")
    code, _, err = run(["align", str(a), str(xyz)], capsys)
    assert_one_line_error(code, err, "unknown point-cloud extension")
    broken = tmp_path / "broken.ply"
    broken.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 9\n\x00\x01")
    code, _, err = run(["align", str(broken), str(a)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    code, _, err = run(["align", str(a), str(a), "--voxel", "0"], capsys)
    assert_one_line_error(code, err, "--voxel must be > 0")
    code, _, err = run(
        ["align", str(a), str(a), "--write-aligned", str(tmp_path / "x.obj")], capsys
    )
    assert_one_line_error(code, err, "unknown point-cloud extension")
