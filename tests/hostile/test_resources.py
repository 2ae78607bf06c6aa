"""Family 10: inputs that would exhaust memory or time are refused up front, in one line.

``anomap thermal /dev/zero`` once grew to 6 GB in ten seconds, and a FIFO blocks a reader
forever: every reader of a file refuses what is not a regular file (anomap.inputs). A 50 MB rig
of 1.2 M sensors did not finish in 5 minutes: YAML files have a size limit, and a rig a sensor
limit, each with a message that says which limit and what to do.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path

import pytest
from tests.hostile.harness import Case, cases_param, run_case

from anomap.inputs import MAX_YAML_BYTES
from anomap.rig.model import MAX_RIG_SENSORS

Prepare = Callable[[Path, Mapping[str, Path]], None]


def _fifo(name: str) -> Prepare:
    def prepare(tmp: Path, _places: Mapping[str, Path]) -> None:
        os.mkfifo(tmp / name)

    return prepare


def _rig_of(sensors: int) -> Prepare:
    def prepare(tmp: Path, _places: Mapping[str, Path]) -> None:
        lines = ["sensors:"] + [f"  imu{i}: {{kind: imu, topic: /imu{i}}}" for i in range(sensors)]
        (tmp / "big.yaml").write_text("\n".join(lines) + "\n")

    return prepare


def _huge_yaml(tmp: Path, _places: Mapping[str, Path]) -> None:
    # a valid rig, then a comment that takes the file past the limit
    rig = "sensors:\n  lidar: {kind: lidar, topic: /velodyne_points}\n"
    (tmp / "huge.yaml").write_text(rig + "#" + "x" * MAX_YAML_BYTES + "\n")


needs_fifo = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")

CASES = [
    Case(
        "thermal-dev-zero",
        ("thermal", "/dev/zero", "--out", "{tmp}/celsius.tiff"),
        message="/dev/zero is a character device",
    ),
    Case(
        "thermal-fifo",
        ("thermal", "{tmp}/frame.png", "--out", "{tmp}/celsius.tiff"),
        message="frame.png is a FIFO",
        prepare=_fifo("frame.png"),
    ),
    Case(
        "info-recording-fifo",
        ("info", "{tmp}/run.bag"),
        message="run.bag is a FIFO",
        prepare=_fifo("run.bag"),
    ),
    Case(
        "info-recording-dev-zero",
        ("info", "/dev/zero"),
        message="/dev/zero is a character device",
    ),
    Case(
        "info-cloud-fifo",
        ("info", "{tmp}/cloud.ply"),
        message="point-cloud file",
        prepare=_fifo("cloud.ply"),
    ),
    Case(
        "rig-fifo",
        ("info", "{tiny}", "--rig", "{tmp}/rig.yaml"),
        message="rig.yaml is a FIFO",
        prepare=_fifo("rig.yaml"),
    ),
    Case(
        "rig-dev-zero",
        ("info", "{tiny}", "--rig", "/dev/zero"),
        message="/dev/zero is a character device",
    ),
    Case(
        "config-fifo",
        ("map", "{tiny}", "--rig", "{tiny_rig}", "--config", "{tmp}/map.yaml", "--out", "{out}"),
        message="map.yaml is a FIFO",
        prepare=_fifo("map.yaml"),
    ),
    Case(
        "trajectory-fifo",
        (
            "keyframes",
            "{tiny}",
            "--rig",
            "{tiny_rig}",
            "--trajectory",
            "{tmp}/poses.tum",
            "--out",
            "{out}",
        ),
        message="trajectory file",
        prepare=_fifo("poses.tum"),
    ),
    Case(
        "rig-too-many-sensors",
        ("info", "{tiny}", "--rig", "{tmp}/big.yaml"),
        message=f"names {MAX_RIG_SENSORS + 1} sensors, more than the {MAX_RIG_SENSORS}",
        prepare=_rig_of(MAX_RIG_SENSORS + 1),
    ),
    Case(
        "rig-yaml-too-big",
        ("info", "{tiny}", "--rig", "{tmp}/huge.yaml"),
        message="more than the 4.0 MiB anomap reads as a YAML file",
        prepare=_huge_yaml,
    ),
    Case(
        "config-yaml-too-big",
        ("map", "{tiny}", "--rig", "{tiny_rig}", "--config", "{tmp}/huge.yaml", "--out", "{out}"),
        message="more than the 4.0 MiB",
        prepare=_huge_yaml,
    ),
]


@needs_fifo
@cases_param(CASES)
def test_resource_limit(
    case: Case, tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run_case(case, tmp_path, hostile_places, capsys)


def test_a_rig_at_the_sensor_limit_loads(tmp_path: Path) -> None:
    from anomap.rig.model import load_rig

    _rig_of(MAX_RIG_SENSORS)(tmp_path, {})
    assert len(load_rig(tmp_path / "big.yaml").sensors) == MAX_RIG_SENSORS


def test_the_yaml_limit_is_a_keyword(tmp_path: Path) -> None:
    from anomap.config.loading import read_yaml
    from anomap.errors import InputError

    path = tmp_path / "settings.yaml"
    path.write_text("".join(f"k{i}: {i}\n" for i in range(30)))
    assert read_yaml(path) == {f"k{i}": i for i in range(30)}
    with pytest.raises(InputError, match="more than the 100 bytes"):
        read_yaml(path, max_bytes=100)


def test_compressed_chunks_inflate_no_further_than_their_size_field() -> None:
    """A chunk of a few bytes may inflate to gigabytes (a zip bomb): the scanners of damaged
    bags decode no more than the chunk header's uncompressed size."""
    import bz2

    import lz4.frame

    from anomap.io.recording.ros1scan import _partial_decompress
    from anomap.io.recording.rosbag import _decompress_partial

    zeros = b"\0" * 20_000_000
    bombs = {"bz2": bz2.compress(zeros), "lz4": lz4.frame.compress(zeros)}
    for compression, bomb in bombs.items():
        assert len(bomb) < 100_000
        for complete in (True, False):
            assert len(_partial_decompress(compression, bomb, complete, 1000)) == 1000
    assert len(_decompress_partial("lz4", bombs["lz4"], complete=True, size=1000)) == 1000
    zstd = pytest.importorskip("backports.zstd")
    bomb = zstd.compress(zeros)
    assert len(_decompress_partial("zstd", bomb, complete=True, size=1000)) == 1000
