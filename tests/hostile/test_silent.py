"""Family 9: input that used to be accepted silently and gave a wrong result later (a repeated
YAML key, a detector without its camera, a trajectory of another recording, a folder given
twice, an empty base frame): one line, exit 2, naming what is repeated or missing."""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Mapping
from pathlib import Path

import pytest
from tests.hostile.harness import Case, Prepare, cases_param, run_case

# --- inputs the cases write ---------------------------------------------------------------------

#: a rig of the tiny bag's topics whose second ``lidar:`` (line 5) would replace the first
DUPLICATE_SENSOR_RIG = """\
sensors:
  lidar: {kind: lidar, topic: /velodyne_points}
  thermal:
    {kind: thermal, topic: /thermal/image_raw, camera_info_topic: /thermal/camera_info}
  lidar: {kind: imu, topic: /imu}
"""

DUPLICATE_TOP_RIG = """\
base_frame: base_link
sensors:
  lidar: {kind: lidar, topic: /velodyne_points}
base_frame: body
"""

DUPLICATE_NESTED_RIG = """\
sensors:
  lidar:
    kind: lidar
    topic: /velodyne_points
    topic: /ouster/points
"""

THREE_TIMES_RIG = """\
sensors:
  lidar: {kind: lidar, topic: /velodyne_points, kind: imu, kind: odometry}
"""

#: anchors and merge keys are YAML's own way to override: not a repeated key
MERGED_RIG = """\
sensors:
  lidar: &lidar {kind: lidar, topic: /velodyne_points}
  thermal:
    <<: *lidar
    kind: thermal
    topic: /thermal/image_raw
    camera_info_topic: /thermal/camera_info
    units: centikelvin
"""

INTRINSICS_RIG = """\
sensors:
  lidar: {kind: lidar, topic: /velodyne_points}
  thermal: {kind: thermal, topic: /thermal/image_raw, intrinsics_file: cam.yaml}
"""

ROS_CAMERA_YAML = """\
image_width: 16
image_height: 12
camera_matrix: {rows: 3, cols: 3, data: [20, 0, 8, 0, 20, 6, 0, 0, 1]}
image_width: 32
"""


def _write(name: str, text: str) -> Prepare:
    def prepare(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
        (tmp / name).write_text(text)
        return {}

    return prepare


def _with_intrinsics(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    (tmp / "rig.yaml").write_text(INTRINSICS_RIG)
    (tmp / "cam.yaml").write_text(ROS_CAMERA_YAML)
    return {}


def _folder_copy(tmp: Path, env: Mapping[str, Path], name: str) -> dict[str, Path]:
    """A writable copy of the sample's folder recording with the first top-level key of
    ``name`` given again at the end."""
    rec = tmp / "rec"
    shutil.copytree(env["sample"] / "recording", rec)
    path = rec / name
    path.chmod(0o644)
    text = path.read_text()
    first = next(line for line in text.splitlines() if re.match(r"^\w+:", line))
    path.write_text(text.rstrip("\n") + "\n" + first + "\n")
    return {"rec": rec}


def _masks_folder(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    (tmp / "masks").mkdir()
    return {"masks": tmp / "masks"}


def _inspection(folder: Path, recording: Path, start_ns: int = 0) -> Path:
    """An inspect output folder as far as history and --baseline read it."""
    folder.mkdir(parents=True)
    manifest = {
        "schema_version": 1,
        "recording": str(recording),
        "recording_start_ns": start_ns,
        "ran_utc": "2026-01-01T00:00:00Z",
    }
    (folder / "inspection.json").write_text(json.dumps(manifest))
    (folder / "findings.json").write_text(json.dumps({"findings": []}))
    return folder


def _inspections(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    a = _inspection(tmp / "a", env["tiny"], 1)
    _inspection(tmp / "b", env["tiny"], 2)
    (tmp / "link").symlink_to(a)
    return {}


def _baseline_of_the_sample(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    _inspection(tmp / "old", env["sample"] / "recording")
    return {}


def _dataset(baselines: str, samples: str) -> Prepare:
    def prepare(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
        rows = "\n".join(
            f"  - {{recording: {s}, split: train, labels: {{deformation: 0, leakage: 0}}}}"
            for s in samples.split(",")
        )
        (tmp / "dataset.yaml").write_text(f"baselines: [{baselines}]\nsamples:\n{rows}\n")
        return {}

    return prepare


def _shifted_trajectory(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    """The sample's own trajectory 1000 s later: another recording's."""
    lines = []
    for line in (env["sample"] / "truth" / "trajectory.tum").read_text().splitlines():
        if line.startswith("#") or not line.strip():
            lines.append(line)
            continue
        stamp, rest = line.split(" ", 1)
        seconds, _, fraction = stamp.partition(".")
        lines.append(f"{int(seconds) + 1000}.{fraction} {rest}")
    (tmp / "other.tum").write_text("\n".join(lines) + "\n")
    return {}


def _check_keyframes(tmp: Path) -> None:
    assert (tmp / "out" / "keyframes.tum").is_file()
    assert list((tmp / "out").glob("*.png"))


SAMPLE = ("{sample}/recording", "--rig", "{sample}/rig.yaml")

CASES = [
    # --- a key given twice in a YAML file: the last one used to win ---
    Case(
        "rig-sensor-twice",
        ("info", "{tiny}", "--rig", "{tmp}/rig.yaml"),
        message="rig.yaml: key 'lidar' appears twice (lines 2 and 5) in 'sensors'; keep one",
        prepare=_write("rig.yaml", DUPLICATE_SENSOR_RIG),
    ),
    Case(
        "rig-sensor-twice-inspect",
        ("inspect", "{tiny}", "--rig", "{tmp}/rig.yaml", "--out", "{out}"),
        message="key 'lidar' appears twice (lines 2 and 5) in 'sensors'",
        prepare=_write("rig.yaml", DUPLICATE_SENSOR_RIG),
    ),
    Case(
        "rig-top-level-key-twice",
        ("info", "{tiny}", "--rig", "{tmp}/rig.yaml"),
        message="key 'base_frame' appears twice (lines 1 and 4) at the top level",
        prepare=_write("rig.yaml", DUPLICATE_TOP_RIG),
    ),
    Case(
        "rig-nested-key-twice",
        ("info", "{tiny}", "--rig", "{tmp}/rig.yaml"),
        message="key 'topic' appears twice (lines 4 and 5) in 'sensors.lidar'",
        prepare=_write("rig.yaml", DUPLICATE_NESTED_RIG),
    ),
    Case(
        "rig-flow-key-three-times",
        ("info", "{tiny}", "--rig", "{tmp}/rig.yaml"),
        message="key 'kind' appears 3 times (all on line 2) in 'sensors.lidar'",
        prepare=_write("rig.yaml", THREE_TIMES_RIG),
    ),
    Case(
        "rig-merge-key-overridden-is-fine",
        ("info", "{tiny}", "--rig", "{tmp}/rig.yaml"),
        code=0,
        stdout="thermal",
        prepare=_write("rig.yaml", MERGED_RIG),
    ),
    Case(
        "intrinsics-file-key-twice",
        ("info", "{tiny}", "--rig", "{tmp}/rig.yaml"),
        message="cam.yaml: key 'image_width' appears twice (lines 1 and 4) at the top level",
        prepare=_with_intrinsics,
    ),
    Case(
        "config-key-twice",
        ("inspect", "{tiny}", "--rig", "{tiny_rig}", "--out", "{out}", "--config", "{tmp}/c.yaml"),
        message="c.yaml: key 'voxel_m' appears twice (lines 2 and 3) in 'mapping'",
        prepare=_write("c.yaml", "mapping:\n  voxel_m: 0.05\n  voxel_m: 0.1\n"),
    ),
    Case(
        "model-yaml-key-twice",
        (*("inspect", *SAMPLE, "--out", "{out}"), "--model", "{tmp}/model.yaml"),
        message="model.yaml: key 'classes' appears twice (lines 2 and 3) at the top level",
        prepare=_write("model.yaml", "model: m.onnx\nclasses: [crack]\nclasses: [spall]\n"),
        warnings_ok=True,
    ),
    Case(
        "dataset-yaml-key-twice",
        ("change", "features", "{tmp}/dataset.yaml", "--out", "{out}"),
        message="dataset.yaml: key 'baselines' appears twice (lines 1 and 2) at the top level",
        prepare=_write("dataset.yaml", "baselines: [b0]\nbaselines: [b1]\nsamples: []\n"),
    ),
    Case(
        "recording-yaml-key-twice",
        ("info", "{rec}"),
        message="recording.yaml: key 'format' appears twice",
        prepare=lambda tmp, env: _folder_copy(tmp, env, "recording.yaml"),
    ),
    Case(
        "calibration-yaml-key-twice",
        ("info", "{rec}"),
        message="calibration.yaml: key 'tf_static_stamp_ns' appears twice",
        prepare=lambda tmp, env: _folder_copy(tmp, env, "calibration.yaml"),
    ),
    # --- a built-in RGB detector without an RGB camera: refused before the mapping ---
    Case(
        "detect-cracks-without-rgb",
        ("inspect", *SAMPLE, "--out", "{out}", "--detect", "cracks"),
        message="--detect cracks finds cracks in RGB images, but the rig has no rgb camera",
    ),
    Case(
        "detect-spalls-on-thermal",
        ("inspect", *SAMPLE, "--out", "{out}", "--detect", "spalls", "--defect-camera", "thermal"),
        message="--defect-camera 'thermal' is not an rgb camera",
    ),
    Case(
        "detect-cracks-from-config",
        ("inspect", *SAMPLE, "--out", "{out}", "--config", "{tmp}/c.yaml"),
        message="the rig has no rgb camera (cameras: thermal (thermal), acoustic (acoustic))",
        prepare=_write("c.yaml", "defects:\n  detector: cracks\n"),
    ),
    Case(
        "defect-camera-not-in-rig",
        ("inspect", *SAMPLE, "--out", "{out}", "--masks", "{masks}", "--defect-camera", "rgb"),
        message="--defect-camera 'rgb' is not a camera of the rig; its cameras: thermal",
        prepare=_masks_folder,
    ),
    # --- keyframes without poses for the images ---
    Case(
        "keyframes-empty-trajectory",
        ("keyframes", *SAMPLE, "--trajectory", "{tmp}/t.tum", "--out", "{out}"),
        message="t.tum holds no poses",
        prepare=_write("t.tum", ""),
    ),
    Case(
        "keyframes-comments-only-trajectory",
        ("keyframes", *SAMPLE, "--trajectory", "{tmp}/t.tum", "--out", "{out}"),
        message="t.tum holds no poses",
        prepare=_write("t.tum", "# timestamp tx ty tz qx qy qz qw\n\n"),
    ),
    Case(
        "keyframes-trajectory-of-another-time",
        ("keyframes", *SAMPLE, "--trajectory", "{tmp}/other.tum", "--out", "{out}"),
        message="does not overlap the 10 images of thermal",
        prepare=_shifted_trajectory,
    ),
    Case(
        "keyframes-own-trajectory-is-fine",
        ("keyframes", *SAMPLE, "--trajectory", "{sample}/truth/trajectory.tum", "--out", "{out}"),
        code=0,
        stdout="keyframes of 10 posed images",
        check=_check_keyframes,
    ),
    # --- one folder given twice ---
    Case(
        "history-same-folder-twice",
        ("history", "{tmp}/a", "{tmp}/b", "{tmp}/a"),
        message="a is given twice (inspections 1 and 3, the same folder)",
        prepare=_inspections,
    ),
    Case(
        "history-same-folder-spelt-twice",
        ("history", "{tmp}/a", "{tmp}/b/../a"),
        message="is given twice (inspections 1 and 2",
        prepare=_inspections,
    ),
    Case(
        "history-folder-and-a-link-to-it",
        ("history", "{tmp}/link", "{tmp}/a"),
        message="is given twice",
        prepare=_inspections,
    ),
    Case(
        "history-two-folders-is-fine",
        ("history", "{tmp}/a", "{tmp}/b"),
        code=0,
        stdout="2 inspections",
        prepare=_inspections,
    ),
    Case(
        "dataset-baseline-twice",
        ("change", "features", "{tmp}/dataset.yaml", "--out", "{out}"),
        message="baseline 'b00' is listed twice in 'baselines' (entries 1 and 3",
        prepare=_dataset("b00, b01, b00", "s0"),
    ),
    Case(
        "dataset-baseline-twice-spelt-differently",
        ("change", "features", "{tmp}/dataset.yaml", "--out", "{out}"),
        message="baseline './b00' is listed twice",
        prepare=_dataset("b00, ./b00", "s0"),
    ),
    Case(
        "dataset-sample-twice",
        ("change", "features", "{tmp}/dataset.yaml", "--out", "{out}"),
        message="sample 'x/../s0' is listed more than once in 'samples' (entries 1 and 2)",
        prepare=_dataset("b00", "s0,x/../s0"),
    ),
    Case(
        "dataset-sample-is-a-baseline",
        ("change", "features", "{tmp}/dataset.yaml", "--out", "{out}"),
        message="sample 'b01' is also baseline 'b01'",
        prepare=_dataset("b00, b01", "s0,b01"),
    ),
    Case(
        "inspect-baseline-twice",
        (*("inspect", *SAMPLE, "--out", "{out}"), "--baseline", "{tmp}/a", "--baseline", "{tmp}/a"),
        message="is given twice (baselines 1 and 2, the same folder)",
        prepare=_inspections,
    ),
    Case(
        "inspect-config-baselines-twice",
        ("inspect", *SAMPLE, "--out", "{out}", "--config", "{tmp}/c.yaml"),
        message="--baseline b00 is given twice",
        prepare=_write("c.yaml", "change:\n  baselines: [b00, b00]\n"),
    ),
    Case(
        "inspect-baseline-of-the-same-recording",
        ("inspect", *SAMPLE, "--out", "{out}", "--baseline", "{tmp}/old"),
        message="is an inspection of",
        prepare=_baseline_of_the_sample,
    ),
    # --- an empty base frame (a later error blamed the /tf_static publisher) ---
    Case(
        "rig-init-empty-base-frame",
        ("rig", "init", "{tiny}", "--out", "{tmp}/rig.yaml", "--base-frame", ""),
        message="base frame '' is empty",
    ),
    Case(
        "rig-init-blank-base-frame",
        ("rig", "init", "{tiny}", "--out", "{tmp}/rig.yaml", "--base-frame", "  "),
        message="base frame '  ' is empty",
    ),
    Case(
        "rig-file-empty-base-frame",
        ("info", "{tiny}", "--rig", "{tmp}/rig.yaml"),
        message="base_frame '' is empty; name the robot body frame",
        prepare=_write(
            "rig.yaml",
            'base_frame: ""\nsensors:\n  lidar: {kind: lidar, topic: /velodyne_points}\n',
        ),
    ),
]


@cases_param(CASES)
def test_silently_accepted(
    case: Case, tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run_case(case, tmp_path, hostile_places, capsys)
