"""The rig file: valid rigs load, every kind of mistake gets one line naming the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from anomap.errors import InputError, RigError
from anomap.rig.model import DoubleSphereIntrinsics, FovIntrinsics, PinholeIntrinsics, load_rig

ISSUE_RIG = """\
base_frame: base_link
sensors:
  lidar:    {kind: lidar, topic: /velodyne_points}
  thermal:  {kind: thermal, topic: /thermal/image_raw, camera_info_topic: /thermal/camera_info, units: centikelvin}
  acoustic: {kind: acoustic, topic: /acoustic/spl, camera_info_topic: /acoustic/camera_info, units: db}
  imu:      {kind: imu, topic: /imu/data}
  env_temperature: {kind: env_temperature, topic: /env/temperature}
  env_humidity:    {kind: env_humidity, topic: /env/humidity}
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "rig.yaml"
    path.write_text(text)
    return path


def test_the_rig_of_the_issue_loads(tmp_path: Path) -> None:
    rig = load_rig(write(tmp_path, ISSUE_RIG))
    assert rig.base_frame == "base_link"
    assert set(rig.sensors) == {
        "lidar",
        "thermal",
        "acoustic",
        "imu",
        "env_temperature",
        "env_humidity",
    }
    assert rig.sensors["thermal"].units == "centikelvin"
    assert rig.sensors["lidar"].units is None
    assert rig.by_kind("imu") == {"imu": rig.sensors["imu"]}


def test_units_default_per_kind(tmp_path: Path) -> None:
    rig = load_rig(
        write(
            tmp_path, "sensors:\n  d: {kind: depth, topic: /d}\n  t: {kind: thermal, topic: /t}\n"
        )
    )
    assert rig.sensors["d"].units == "mm"
    assert rig.sensors["t"].units == "centikelvin"


def test_intrinsics_variants(tmp_path: Path) -> None:
    rig = load_rig(
        write(
            tmp_path,
            """\
sensors:
  a: {kind: rgb, topic: /a, intrinsics: {width: 640, height: 480, fx: 500, fy: 500, cx: 320, cy: 240}}
  b: {kind: thermal, topic: /b, intrinsics: {model: fov, width: 640, height: 480, hfov_deg: 51, vfov_deg: 39}}
  c: {kind: rgb, topic: /c, intrinsics: {model: double_sphere, width: 2048, height: 1536, fx: 648, fy: 647, cx: 1021, cy: 790, xi: -0.16, alpha: 0.59}}
""",
        )
    )
    assert isinstance(rig.sensors["a"].intrinsics, PinholeIntrinsics)
    assert isinstance(rig.sensors["b"].intrinsics, FovIntrinsics)
    assert isinstance(rig.sensors["c"].intrinsics, DoubleSphereIntrinsics)


def test_intrinsics_file_is_relative_to_the_rig(tmp_path: Path) -> None:
    rig = load_rig(
        write(tmp_path, "sensors:\n  c: {kind: rgb, topic: /c, intrinsics_file: F1.json}\n")
    )
    assert rig.sensors["c"].intrinsics_file == (tmp_path / "F1.json").resolve()


def test_round_trip_through_yaml(tmp_path: Path) -> None:
    from anomap.io.yamlfile import save_yaml

    rig = load_rig(write(tmp_path, ISSUE_RIG))
    again = load_rig(save_yaml(tmp_path / "again.yaml", rig.to_yaml_dict()))
    assert again == rig


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            "sensors:\n  l: {kindd: lidar, topic: /x}\n",
            "unknown key 'kindd' at sensors.l.kindd (did you mean 'kind'?)",
        ),
        (
            "sensors:\n  l: {kind: lidr, topic: /x}\n",
            "'lidr' is not allowed (did you mean 'lidar'?)",
        ),
        ("sensors:\n  t: {kind: thermal, topic: /x, units: kelvn}\n", "did you mean 'kelvin'?"),
        ("sensors:\n  t: {kind: acoustic, topic: /x, units: celsius}\n", "allowed: db"),
        ("sensors:\n  t: {kind: lidar, topic: x}\n", "must start with '/'"),
        ("sensors: {}\n", "names no sensors"),
        (
            "base_frme: base_link\nsensors:\n  l: {kind: lidar, topic: /x}\n",
            "did you mean 'base_frame'?",
        ),
        ("sensors:\n  l: {kind: imu, topic: /x, camera_info_topic: /c}\n", "has no camera model"),
        (
            "sensors:\n  t: {kind: rgb, topic: /x, intrinsics: {model: fovv, width: 1}}\n",
            "unknown model 'fovv'",
        ),
        (
            "sensors:\n  t: {kind: rgb, topic: /x, extrinsics: {parent: b, translation: [0, 0, 0], rotation_xyzw: [0, 0, 0, 2]}}\n",
            "unit quaternion",
        ),
        ("- just\n- a list\n", "expected a mapping"),
    ],
)
def test_mistakes_get_one_line_naming_the_key(tmp_path: Path, text: str, expected: str) -> None:
    with pytest.raises(RigError) as err:
        load_rig(write(tmp_path, text))
    message = str(err.value)
    assert expected in message
    assert "\n" not in message
    assert message.startswith(str(tmp_path / "rig.yaml"))


def test_invalid_yaml_names_the_line(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="invalid YAML at line 3"):
        load_rig(write(tmp_path, "sensors:\n  l: {kind: lidar, topic: /x\n"))


def test_missing_rig_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        load_rig(tmp_path / "nope.yaml")
