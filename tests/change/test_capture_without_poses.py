"""Captures without any pose source (a fixed station, a handheld hub: no /tf, no odometry):
taken in their own frame with ``global_alignment: fpfh_ransac_icp``, refused without it."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from anomap.change.associate import global_transform
from anomap.change.capture import load_captures
from anomap.change.config import AssociationConfig, ChangeConfig
from anomap.change.extract import load_prepared, prepare_inspection
from anomap.errors import InputError


@pytest.fixture(scope="module")
def inspections(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(a simulated stop-and-capture inspection, the same with its /tf and odometry removed
    from the recording and the rig)."""
    from anomap.sim.simulate import SimConfig, simulate

    root = tmp_path_factory.mktemp("nopose")
    posed = root / "posed"
    simulate(SimConfig(scene="plenum", scale=0.1, duration_s=4.5, format="folder"), posed)
    bare = root / "bare"
    shutil.copytree(posed, bare)
    manifest = bare / "recording" / "recording.yaml"
    data = yaml.safe_load(manifest.read_text())
    for name in ("tf", "odometry"):
        (bare / "recording" / data["sensors"].pop(name)["files"]).unlink()
    manifest.write_text(yaml.safe_dump(data, sort_keys=False))
    rig = yaml.safe_load((bare / "rig.yaml").read_text())
    del rig["sensors"]["odometry"]
    (bare / "rig.yaml").write_text(yaml.safe_dump(rig, sort_keys=False))
    return posed, bare


def test_a_capture_without_poses_is_refused_naming_the_setting(
    inspections: tuple[Path, Path],
) -> None:
    _, bare = inspections
    with pytest.raises(InputError, match="global_alignment: fpfh_ransac_icp") as err:
        load_captures(bare, masks="truth")
    assert "no odometry sensor" in str(err.value)
    with pytest.raises(InputError, match="fpfh_ransac_icp"):
        load_prepared(bare, ChangeConfig())


def test_fpfh_ransac_icp_takes_it_in_its_own_frame_and_registers_it(
    inspections: tuple[Path, Path],
) -> None:
    posed_dir, bare = inspections
    bare_caps = load_captures(bare, masks="truth", global_alignment="fpfh_ransac_icp")
    posed = load_captures(posed_dir, masks="truth")
    assert len(bare_caps) == len(posed) >= 2
    T_base_depth = bare_caps[0].T_map_cam
    for b, p in zip(bare_caps, posed, strict=True):
        assert b.stamp_ns == p.stamp_ns
        # the base at the identity: every depth camera pose is its extrinsics
        np.testing.assert_allclose(b.T_map_cam, T_base_depth)
        # thermal onto depth depends only on the hub's own geometry (it stood still)
        np.testing.assert_allclose(b.thermal_c, p.thermal_c, equal_nan=True)
    # the registration places a pose-free capture where the robot's poses put it
    cfg = ChangeConfig(association=AssociationConfig(global_alignment="fpfh_ransac_icp"))
    base = prepare_inspection(posed, cfg)
    placed = []
    for b, p in zip(bare_caps, posed, strict=True):
        g = global_transform(prepare_inspection([b], cfg).cloud, base.cloud, cfg.association)
        truth = p.T_map_cam @ np.linalg.inv(b.T_map_cam)
        if g.ok:
            assert g.method == "fpfh_ransac_icp"
            assert np.linalg.norm(g.T_base_test[:3, 3] - truth[:3, 3]) < 0.03
            cos = (np.trace(g.T_base_test[:3, :3].T @ truth[:3, :3]) - 1) / 2
            assert np.degrees(np.arccos(np.clip(cos, -1, 1))) < 1.0
            placed.append(g)
    assert placed, "no pose-free capture registered onto the posed baseline"
    # and the change settings load the folder with that mode
    assert len(load_prepared(bare, cfg).cloud.points) > 100
