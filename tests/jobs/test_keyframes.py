"""``anomap keyframes``: the images worth labelling, as PNG named by stamp, with their poses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.cli.helpers import assert_one_line_error, run


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from anomap.sim.simulate import SimConfig, simulate

    out = tmp_path_factory.mktemp("kf") / "sim"
    simulate(
        SimConfig(
            scene="machine_room", duration_s=8.0, scale=0.2, sensors=("lidar_vlp16", "rgb", "imu")
        ),
        out,
    )
    return out


def test_keyframes_are_spaced_named_by_stamp_and_posed(
    sim: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import cv2

    from anomap.io.trajectory import read_tum

    out = tmp_path / "kf"
    args = ["keyframes", str(sim / "recording"), "--rig", str(sim / "rig.yaml")]
    args += ["--trajectory", str(sim / "truth" / "trajectory.tum"), "--out", str(out)]
    code, stdout, err = run([*args, "--min-translation-m", "0.4"], capsys)
    assert code == 0, err
    assert "keyframes of" in stdout and "of rgb" in stdout
    pngs = sorted(out.glob("*.png"))
    cams = read_tum(out / "keyframes.tum")
    assert 2 <= len(pngs) == len(cams)
    # named by the image's header stamp: what `inspect --masks` matches
    assert [int(p.stem) for p in pngs] == cams.stamps_ns.tolist()
    assert all(p.stem.isdigit() for p in pngs)
    # consecutive keyframes 0.4 m apart at least (or turned 30 deg, which this route does not)
    steps = np.linalg.norm(np.diff(cams.T_ref_body[:, :3, 3], axis=0), axis=1)
    assert (steps >= 0.4 - 1e-6).all()
    img = cv2.imread(str(pngs[0]))
    assert img is not None and img.ndim == 3
    assert not list(tmp_path.glob(".kf.partial-*"))


def test_an_unknown_camera_is_one_line(
    sim: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["keyframes", str(sim / "recording"), "--rig", str(sim / "rig.yaml")]
    args += ["--trajectory", str(sim / "truth" / "trajectory.tum"), "--out", str(tmp_path / "k")]
    code, _, err = run([*args, "--camera", "nope"], capsys)
    assert_one_line_error(code, err, "--camera 'nope'")
