"""The STF-Inspector protocol dataset from the simulator: class plan, folders, resumption."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest
import yaml

from anomap.change.study.simdata import (
    DEFORMATION_FAULTS,
    LEAK_FAULTS,
    class_counts,
    make_change_dataset,
    plan_dataset,
    unseen_faults,
)
from anomap.errors import InputError

#: Two capture angles, short dwell and fast turns: a tiny stop-and-capture for the test.
FAST = {"captures_per_point": 2, "dwell_s": 1.0, "turn_rate_deg_s": 180.0}


def test_seed_counts_match_the_papers_test_rates() -> None:
    test = class_counts(69, split="test")
    # Table 6: 31 deformation positives (TP 29/31 = 93.55 %), 38 negatives (FP 1/38 = 2.63 %)
    assert test["10"] + test["11"] == 31
    # Table 7: 35 leakage positives (TP 32/35 = 91.43 %), 34 negatives (FP 2/34 = 5.88 %)
    assert test["01"] + test["11"] == 35
    assert sum(test.values()) == 69
    assert sum(class_counts(58, split="train").values()) == 58
    small = class_counts(24, split="test")
    assert sum(small.values()) == 24 and min(small.values()) >= 1


def test_plan_covers_every_fault_kind_with_labels_from_faults() -> None:
    plans = plan_dataset(n_train=58, n_test=69, n_baselines=3, seed=0)
    assert len(plans) == 130
    assert [p.state for p in plans] == list(range(130))  # one state each: own nuisance, shifts
    assert Counter(p.split for p in plans) == {"baseline": 3, "train": 58, "test": 69}
    kinds = Counter(k for p in plans for k in p.faults)
    assert set(kinds) == set(DEFORMATION_FAULTS) | set(LEAK_FAULTS)
    for p in plans:
        assert p.deformation == int(any(k in DEFORMATION_FAULTS for k in p.faults))
        assert p.leakage == int(any(k in LEAK_FAULTS for k in p.faults))


def test_tiny_dataset_is_written_and_resumed(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    seen: list[tuple[int, int | None]] = []
    ds = make_change_dataset(
        out,
        n_train=1,
        n_test=0,
        n_baselines=1,
        seed=0,
        scale=0.1,
        platform=FAST,
        workers=1,
        progress=lambda d, t: seen.append((d, t)),
    )
    data = yaml.safe_load((out / "dataset.yaml").read_text())
    assert data["baselines"] == ["baselines/b00"]
    assert [s["split"] for s in data["samples"]] == ["train"]
    for entry in [{"recording": b} for b in data["baselines"]] + data["samples"]:
        folder = out / entry["recording"]
        assert (folder / "recording").is_dir()
        assert (folder / "rig.yaml").is_file()
        assert (folder / "truth" / "faults.json").is_file()
        assert (folder / "truth" / "masks" / "thermal").is_dir()
        sample = yaml.safe_load((folder / "sample.yaml").read_text())
        if "labels" in entry:
            assert sample["plan"]["labels"] == entry["labels"]
        assert sample["wall_s"] > 0
    # every inspection is its own state: its own ambient air (seed Eq. 6) and AGV shifts
    b = yaml.safe_load((out / "baselines" / "b00" / "sample.yaml").read_text())
    s = yaml.safe_load((out / "samples" / "s000" / "sample.yaml").read_text())
    assert b["ambient"] != s["ambient"]
    assert (out / "baselines" / "b00" / "truth" / "trajectory.tum").read_text() != (
        out / "samples" / "s000" / "truth" / "trajectory.tum"
    ).read_text()
    assert seen[-1] == (2, 2)
    assert len(ds.generated()) == 2
    protocol = yaml.safe_load((out / "protocol.yaml").read_text())
    assert protocol["timing_s"]["cpu_median"] > 0
    # a stale partial sample is cleaned, complete ones are kept
    (out / "samples" / ".s001.partial-x").mkdir()
    again = make_change_dataset(
        out, n_train=1, n_test=0, n_baselines=1, scale=0.1, platform=FAST, workers=1
    )
    assert not again.generated()
    assert not list((out / "samples").glob(".*"))
    with pytest.raises(InputError, match="other options"):
        make_change_dataset(out, n_train=1, n_test=0, n_baselines=1, scale=0.1, workers=1)


def test_unseen_faults_are_listed() -> None:
    records = [
        {
            "plan": {"name": "samples/s000", "faults": ["displacement_large"]},
            "fault_pixels": {"185": {"rgb": 0, "depth": 0, "thermal": 0}},
        },
        {
            "plan": {"name": "samples/s001", "faults": ["foreign_object"]},
            "fault_pixels": {"193": {"rgb": 12, "depth": 0, "thermal": 1}},
        },
    ]
    assert unseen_faults(records) == [
        {"sample": "samples/s000", "object_id": 185, "faults": ["displacement_large"]}
    ]
