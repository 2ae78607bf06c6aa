"""The one YAML loader: libyaml's speed, and a key given twice is an error naming both lines."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from anomap.config.loading import parse_yaml, read_yaml
from anomap.errors import InputError


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("a: 1\nb: 2\na: 3\n", "key 'a' appears twice (lines 1 and 3) at the top level"),
        ("s:\n  x:\n    k: 1\n    k: 2\n", "key 'k' appears twice (lines 3 and 4) in 's.x'"),
        ("s:\n  - {k: 1, k: 2}\n", "key 'k' appears twice (both on line 2) in 's.0'"),
        ("k: 1\nk: 2\nk: 3\n", "key 'k' appears 3 times (lines 1, 2 and 3)"),
        # keys that are equal once loaded, though spelt differently
        ("1: a\n0x1: b\n", "key 1 appears twice (lines 1 and 2)"),
        ("'k': 1\nk: 2\n", "key 'k' appears twice"),
    ],
)
def test_a_repeated_key_names_both_lines(text: str, message: str) -> None:
    with pytest.raises(InputError) as err:
        parse_yaml(text, source="rig.yaml")
    assert str(err.value).startswith("rig.yaml: ")
    assert message in str(err.value)
    assert str(err.value).endswith("; keep one")


def test_merge_keys_and_aliases_are_no_repeats() -> None:
    text = "base: &b {x: 1, y: 2}\none:\n  <<: *b\n  x: 3\ntwo: *b\n"
    assert parse_yaml(text) == {
        "base": {"x": 1, "y": 2},
        "one": {"x": 3, "y": 2},
        "two": {"x": 1, "y": 2},
    }


def test_files_other_tools_write_may_repeat_keys() -> None:
    assert parse_yaml("a: 1\na: 2\n", unique_keys=False) == {"a": 2}


def test_the_loader_stays_on_libyaml() -> None:
    from anomap.config.loading import _UniqueKeyLoader

    if hasattr(yaml, "CSafeLoader"):
        assert issubclass(_UniqueKeyLoader, yaml.CSafeLoader)


def test_read_yaml_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "config.yaml"
    path.write_text("mapping:\n  voxel_m: 0.05\n  voxel_m: 0.1\n")
    with pytest.raises(
        InputError, match=rf"^{re.escape(str(path))}: key 'voxel_m' appears twice \(lines 2 and 3\)"
    ):
        read_yaml(path)
