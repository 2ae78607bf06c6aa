"""Families 3 and 5: an output is never an input or inside one, and an output that cannot be
written is refused before the work starts (exit 2, one line, nothing left)."""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest
from tests.hostile.harness import Case, cases_param, run_case, two_findings_runs


def _copy_sample(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    rec = tmp / "rec"
    shutil.copytree(env["sample"] / "recording", rec)
    shutil.copy(env["sample"] / "rig.yaml", tmp / "rig.yaml")
    return {"rec": rec, "rig": tmp / "rig.yaml"}


def _clouds(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    from anomap.core.pointcloud import PointCloud
    from anomap.io.pointcloud import write_point_cloud

    xyz = np.random.default_rng(0).uniform(0, 5, size=(2000, 3))
    write_point_cloud(tmp / "A.ply", PointCloud(xyz, {}))
    write_point_cloud(tmp / "B.ply", PointCloud(xyz + 0.01, {}))
    return {"A": tmp / "A.ply", "B": tmp / "B.ply"}


def _thermal_tiff(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    import tifffile

    tifffile.imwrite(tmp / "x.tif", np.full((24, 32), 21.5, np.float32))
    return {"x": tmp / "x.tif"}


CASES = [
    # family 3: outputs onto inputs
    Case(
        "align-out-is-map-b",
        ("align", "{A}", "{B}", "--out", "{B}"),
        prepare=_clouds,
        message="is an input",
    ),
    Case(
        "align-write-aligned-onto-a",
        ("align", "{A}", "{B}", "--write-aligned", "{A}"),
        prepare=_clouds,
        message="is an input",
    ),
    Case(
        "align-out-and-aligned-the-same",
        ("align", "{A}", "{B}", "--out", "{tmp}/T.txt", "--write-aligned", "{tmp}/T.txt"),
        prepare=_clouds,
        message="is an input",
    ),
    Case(
        "repeat-out-is-a-findings-input",
        ("repeat", "{run1}", "{f}", "--out", "{f}"),
        prepare=two_findings_runs,
        message="is an input",
    ),
    Case(
        "thermal-out-is-the-input",
        ("thermal", "{x}", "--out", "{x}"),
        prepare=_thermal_tiff,
        message="is an input",
    ),
    Case(
        "thermal-overlay-is-the-input",
        ("thermal", "{x}", "--overlay", "{x}"),
        prepare=_thermal_tiff,
        message="is an input",
    ),
    Case(
        "inspect-out-is-the-recording",
        ("inspect", "{rec}", "--rig", "{rig}", "--out", "{rec}"),
        prepare=_copy_sample,
        message="is an input",
    ),
    Case(
        "inspect-out-inside-the-recording",
        ("inspect", "{rec}", "--rig", "{rig}", "--out", "{rec}/report"),
        prepare=_copy_sample,
        message="inside the input",
    ),
    Case(
        "inspect-out-holds-the-rig",
        ("inspect", "{rec}", "--rig", "{rig}", "--out", "{tmp}"),
        prepare=_copy_sample,
        message="holds the input",
    ),
    Case(
        "map-out-is-the-rig",
        ("map", "{rec}", "--rig", "{rig}", "--out", "{rig}"),
        prepare=_copy_sample,
        message="is an input",
    ),
    Case(
        "keyframes-out-inside-recording",
        (
            "keyframes",
            "{rec}",
            "--rig",
            "{rig}",
            "--trajectory",
            "{rec}/odometry.tum",
            "--out",
            "{rec}/kf",
        ),
        prepare=_copy_sample,
        message="inside the input",
    ),
    Case(
        "rig-init-onto-recording",
        ("rig", "init", "{tiny}", "--out", "{tiny}", "--force"),
        message="is an input",
    ),
    Case(
        "sitemap-out-is-reference",
        ("change", "sitemap", "{A}", "{B}", "--out", "{A}"),
        prepare=_clouds,
        message="is an input",
    ),
    Case(
        "inspect-out-is-a-file",
        ("inspect", "{rec}", "--rig", "{rig}", "--out", "{tmp}/f.txt"),
        prepare=lambda t, e: {**_copy_sample(t, e), **_touch(t / "f.txt")},
        message="not a folder",
    ),
    Case(
        "align-out-is-a-folder",
        ("align", "{A}", "{B}", "--out", "{tmp}"),
        prepare=_clouds,
        message="is a folder",
    ),
    # family 5: outputs that cannot be written, found before the work
    Case(
        "inspect-into-sys",
        ("inspect", "{rec}", "--rig", "{rig}", "--out", "/sys/anomap-out"),
        prepare=_copy_sample,
        message="cannot write",
    ),
    Case(
        "inspect-into-proc",
        ("inspect", "{rec}", "--rig", "{rig}", "--out", "/proc/1/anomap"),
        prepare=_copy_sample,
        message="cannot write",
    ),
    Case(
        "sim-under-a-file",
        ("sim", "plenum", "--out", "{tmp}/f.txt/sim"),
        prepare=lambda t, e: _touch(t / "f.txt"),
        message="is not a folder",
    ),
    Case(
        "thermal-into-sys",
        ("thermal", "{x}", "--out", "/sys/x.tiff"),
        prepare=_thermal_tiff,
        message="cannot write",
    ),
    Case(
        "empty-out",
        ("inspect", "{tiny}", "--rig", "{tiny_rig}", "--out", ""),
        message="current folder",
    ),
    Case("out-is-the-root", ("sim", "plenum", "--out", "/"), message="current folder"),
]


def _touch(path: Path) -> dict[str, Path]:
    path.write_text("not a folder\n")
    return {}


@cases_param(CASES)
def test_output_refused(
    case: Case, tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run_case(case, tmp_path, hostile_places, capsys)


def test_read_only_folder_is_refused_before_the_work(
    tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    """A folder that refuses new files (here a read-only bind of the case folder, where the
    machine allows one; else a file system mounted read-only is not at hand and the test skips)."""
    import os
    import subprocess

    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() != 0:
        ro.chmod(0o555)
    else:
        made = subprocess.run(
            ["mount", "--bind", "-o", "ro", str(ro), str(ro)], capture_output=True, check=False
        )
        if made.returncode != 0:
            pytest.skip("no read-only mount can be made here (mount --bind -o ro refused)")
    try:
        case = Case(
            "into-read-only",
            ("inspect", "{tiny}", "--rig", "{tiny_rig}", "--out", f"{ro}/out"),
            message="cannot write",
        )
        run_case(case, tmp_path, hostile_places, capsys)
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", str(ro)], capture_output=True, check=False)
        ro.chmod(0o755)
