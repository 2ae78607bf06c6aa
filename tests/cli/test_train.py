"""`anomap train cracks`: a tiny run through the CLI, and bad input as one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.cli.helpers import assert_one_line_error, run

pytest.importorskip("torch", reason="anomap train needs PyTorch (the train extra)")


def _folder(root: Path, names: list[str]) -> Path:
    """A CrackForest-style folder: each image a grey road with one dark 2 px line."""
    import cv2

    (root / "image").mkdir(parents=True)
    (root / "seg").mkdir()
    for k, name in enumerate(names):
        img = np.full((32, 48, 3), 170, np.uint8)
        r = 8 + 5 * k
        img[r : r + 2, 4:44] = 50
        cv2.imwrite(str(root / "image" / f"{name}.jpg"), img)
        runs = [f"1 {rr} 4 43" for rr in (r, r + 1)]
        head = "format ascii cr\nwidth 48\nheight 32\nsegments 2\ndata\n"
        (root / "seg" / f"{name}.seg").write_text(head + "\n".join(runs) + "\n")
    return root


def test_train_cracks_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = _folder(tmp_path / "cf", ["001", "002", "003"])
    cfg = tmp_path / "train.yaml"
    cfg.write_text(
        "widths: [4, 8]\ncrop_px: 32\nbatch_size: 2\neval_every: 2\nthreads: 1\n"
        "train_names: ['001', '002']\nselect_names: ['003']\n"
    )
    out = tmp_path / "model"
    code, stdout, err = run(
        ["train", "cracks", str(data), "--out", str(out), "--config", str(cfg), "--steps", "2"],
        capsys,
    )
    assert code == 0, err
    assert "selection images at 2 px" in stdout
    assert (out / "cracks-unet.onnx").is_file() and (out / "config.resolved.yaml").is_file()
    assert "step 2:" in err  # the evaluation lines, beside the progress bar


def test_a_folder_without_labels_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "cf" / "image").mkdir(parents=True)
    code, _, err = run(
        ["train", "cracks", str(tmp_path / "cf"), "--out", str(tmp_path / "m")], capsys
    )
    assert_one_line_error(code, err, "is not a CrackForest folder")
    assert not (tmp_path / "m").exists()


def test_bad_settings_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = _folder(tmp_path / "cf", ["001"])
    cfg = tmp_path / "train.yaml"
    cfg.write_text("crop_px: 30\n")
    code, _, err = run(
        ["train", "cracks", str(data), "--out", str(tmp_path / "m"), "--config", str(cfg)], capsys
    )
    assert_one_line_error(code, err, "crop_px (30) must be a multiple of 16")


def test_a_settings_file_that_is_not_a_mapping_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _folder(tmp_path / "cf", ["001"])
    cfg = tmp_path / "train.yaml"
    cfg.write_text("- steps\n- 3\n")
    code, _, err = run(
        ["train", "cracks", str(data), "--out", str(tmp_path / "m"), "--config", str(cfg)], capsys
    )
    assert_one_line_error(code, err, "expected a mapping of training settings")
