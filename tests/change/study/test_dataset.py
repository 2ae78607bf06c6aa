"""The dataset yaml: paths relative to it, one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from anomap.change.study.dataset import load_dataset
from anomap.errors import InputError


def _write(tmp_path: Path, text: str) -> Path:
    for d in ("b0", "s0", "s1"):
        (tmp_path / d).mkdir(exist_ok=True)
    p = tmp_path / "dataset.yaml"
    p.write_text(text)
    return p


GOOD = """baselines: [b0]
samples:
  - {recording: s0, split: train, labels: {deformation: 1, leakage: 0}}
  - {recording: s1, split: test, labels: {deformation: 0, leakage: 1}}
"""


def test_load_resolves_relative_paths(tmp_path: Path) -> None:
    ds = load_dataset(_write(tmp_path, GOOD))
    assert ds.baselines == (tmp_path / "b0",)
    assert [s.key for s in ds.split("train")] == ["s0"]
    assert ds.split("test")[0].leakage == 1


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (GOOD.replace("split: test", "split: validate"), "split"),
        (GOOD.replace("leakage: 1", "leakage: 2"), "leakage"),
        (GOOD.replace("baselines: [b0]", "baselines: []"), "baselines"),
        (GOOD.replace("recording: s1", "recording: s9"), "does not exist"),
        (GOOD.replace("recording: s1", "recording: s0"), "more than once"),
        (GOOD + "extra: 1\n", "extra"),
        ("baselines: [b0\n", "invalid YAML"),
    ],
)
def test_errors_are_one_line(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(InputError, match=match) as err:
        load_dataset(_write(tmp_path, text))
    assert "\n" not in str(err.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        load_dataset(tmp_path / "none.yaml")
