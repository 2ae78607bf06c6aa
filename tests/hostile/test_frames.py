"""Family 2: bad frames. ``inspect`` and ``map`` stop on the first-image problems ``info --rig``
stops on, with the same line; a later bad frame (NaN/inf pixels, another size) is dropped,
counted per topic and reason in inspection.json and the report; a topic whose frames are mostly
bad stops the run with one line. NaN LiDAR points are "no return" and go silently."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from tests.hostile.harness import Case, Prepare, cases_param, run_case

# --- corrupting a copy of the sample recording ---------------------------------------------------


def _copy(tmp: Path, env: Mapping[str, Path]) -> Path:
    rec = tmp / "recording"
    shutil.copytree(env["sample"] / "recording", rec)
    return rec


def _frame(rec: Path, sensor: str, index: int) -> Path:
    return sorted((rec / sensor).iterdir())[index]


def _rewrite(path: Path, edit: Callable[[np.ndarray], np.ndarray]) -> None:
    """The image file at ``path`` replaced by ``edit`` of its pixels (same format)."""
    import cv2

    pixels = np.asarray(cv2.imread(str(path), cv2.IMREAD_UNCHANGED))
    path.unlink()  # the copy is read-only, as its source
    assert cv2.imwrite(str(path), np.ascontiguousarray(edit(pixels)))


def _nan_pixel(p: np.ndarray) -> np.ndarray:
    p = p.copy()
    p[3, 4] = np.nan
    return p


def _all_inf(p: np.ndarray) -> np.ndarray:
    return np.full_like(p, np.inf)


def _cropped(p: np.ndarray) -> np.ndarray:
    return p[:-2, :-2]


def _frames(*edits: tuple[str, int, Callable[[np.ndarray], np.ndarray]]) -> Prepare:
    """A copy of the sample recording with the given (sensor, frame index, edit)s, as
    ``{rec}``."""

    def prepare(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
        rec = _copy(tmp, env)
        for sensor, index, edit in edits:
            _rewrite(_frame(rec, sensor, index), edit)
        return {"rec": rec}

    return prepare


def _thermal_encoding(encoding: str) -> Prepare:
    def prepare(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
        rec = _copy(tmp, env)
        manifest = rec / "recording.yaml"
        data = yaml.safe_load(manifest.read_text())
        data["sensors"]["thermal"]["encoding"] = encoding
        manifest.unlink()
        manifest.write_text(yaml.safe_dump(data, sort_keys=False))
        return {"rec": rec}

    return prepare


def _nan_lidar_points(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    """Every tenth point of three later sweeps NaN: a driver's "no return"."""
    from anomap.core.pointcloud import PointCloud
    from anomap.io.pointcloud import read_point_cloud, write_point_cloud

    rec = _copy(tmp, env)
    for index in (3, 4, 5):
        path = _frame(rec, "lidar", index)
        cloud = read_point_cloud(path)
        positions = cloud.positions.copy()
        positions[::10] = np.nan
        path.unlink()
        write_point_cloud(path, PointCloud(positions, cloud.fields))
    return {"rec": rec}


def _config(text: str, prepare: Prepare) -> Prepare:
    def both(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
        out = dict(prepare(tmp, env) or {})
        (tmp / "config.yaml").write_text(text)
        return {**out, "config": tmp / "config.yaml"}

    return both


def _dropped(expected: list[dict[str, Any]]) -> Callable[[Path], None]:
    """inspection.json lists exactly ``expected`` as dropped, and the report shows them."""

    def check(tmp: Path) -> None:
        manifest = json.loads((tmp / "out" / "inspection.json").read_text())
        assert manifest["dropped_frames"] == expected
        report = (tmp / "out" / "report.html").read_text()
        assert ("<h2>Dropped frames</h2>" in report) == bool(expected)
        for row in expected:
            assert f"<td>{row['topic']}</td>" in report

    return check


INSPECT = ("inspect", "{rec}", "--rig", "{sample}/rig.yaml", "--out", "{out}")
ACOUSTIC, THERMAL = "/acoustic/spl", "/thermal/image_raw"
RESIZED = "158x118 pixels, not the camera's 160x120"

#: first-image problems: info, inspect and map all stop on them, with the same line
FIRST_IMAGE: dict[str, tuple[Prepare, str]] = {
    "first-acoustic-nan": (_frames(("acoustic", 0, _nan_pixel)), "1 NaN/inf pixels of 3072"),
    "first-thermal-8uc5": (_thermal_encoding("8UC5"), "sends 8UC5 images"),
    "first-thermal-resized": (
        _frames(("thermal", 0, _cropped)),
        "images are 158x118 but its intrinsics (camera_info /thermal/camera_info) are for",
    ),
}

CASES = [
    *(
        Case(
            f"{cmd}-{name}",
            (cmd, "{rec}", "--rig", "{sample}/rig.yaml", *out),
            message=m,
            prepare=p,
        )
        for name, (p, m) in FIRST_IMAGE.items()
        for cmd, out in (("inspect", ("--out", "{out}")), ("map", ("--out", "{out}")))
    ),
    Case(
        "later-acoustic-nan-dropped",
        INSPECT,
        code=0,
        prepare=_frames(("acoustic", 2, _nan_pixel)),
        stdout="report:",
        check=_dropped([{"topic": ACOUSTIC, "reason": "NaN/inf pixels", "frames": 1, "of": 4}]),
    ),
    Case(
        "later-inf-and-resized-dropped",
        INSPECT,
        code=0,
        prepare=_frames(
            ("acoustic", 1, _all_inf), ("thermal", 5, _cropped), ("thermal", 7, _cropped)
        ),
        check=_dropped(
            [
                {"topic": ACOUSTIC, "reason": "NaN/inf pixels", "frames": 1, "of": 4},
                {"topic": THERMAL, "reason": RESIZED, "frames": 2, "of": 10},
            ]
        ),
    ),
    Case(
        "mostly-bad-acoustic",
        INSPECT,
        message="3 of 4 frames of /acoustic/spl are unusable (commonest: NaN/inf pixels, 3 frames)",
        prepare=_frames(*(("acoustic", i, _nan_pixel) for i in (1, 2, 3))),
        warnings_ok=True,
    ),
    Case(
        "no-bad-frame-allowed",
        (*INSPECT, "--config", "{config}"),
        message=f"1 of 10 frames of {THERMAL} are unusable (commonest: {RESIZED}",
        prepare=_config("labeling: {max_dropped_fraction: 0}\n", _frames(("thermal", 4, _cropped))),
        warnings_ok=True,
    ),
    Case(
        "lidar-nan-points-silent",
        INSPECT,
        code=0,
        prepare=_nan_lidar_points,
        check=_dropped([]),
    ),
]


@cases_param(CASES)
def test_bad_frames(
    case: Case, tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    _, _, err = run_case(case, tmp_path, hostile_places, capsys)
    if case.id == "lidar-nan-points-silent":
        assert "dropped" not in err and "NaN" not in err, err
    if case.id == "later-inf-and-resized-dropped":
        # one summary warning for the topic, not one per frame
        lines = [line for line in err.splitlines() if "images of 'thermal'" in line]
        assert len(lines) == 1 and "2 of 10 images" in lines[0], err


@pytest.mark.parametrize("name", sorted(FIRST_IMAGE))
def test_inspect_and_map_stop_with_the_line_info_stops_with(
    name: str,
    tmp_path: Path,
    hostile_places: dict[str, Path],
    capsys: pytest.CaptureFixture[str],
) -> None:
    prepare, message = FIRST_IMAGE[name]
    lines = {}
    for cmd in ("info", "inspect", "map"):
        out = ("--out", "{out}") if cmd != "info" else ()
        case = Case(
            f"{cmd}-{name}",
            (cmd, "{rec}", "--rig", "{sample}/rig.yaml", *out),
            message=message,
            prepare=prepare,
        )
        (tmp_path / cmd).mkdir()
        _, _, err = run_case(case, tmp_path / cmd, hostile_places, capsys)
        lines[cmd] = err.strip().replace(str(tmp_path / cmd), "TMP")
    assert lines["inspect"] == lines["info"] == lines["map"]
