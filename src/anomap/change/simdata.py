"""Moved to anomap.change.study.simdata; this shim goes in the next release."""

from anomap.change.study.simdata import *  # noqa: F403
from anomap.change.study.simdata import (
    DEFORMATION_FAULTS,
    LEAK_FAULTS,
    SEED_TEST_COUNTS,
    SEED_TRAIN_COUNTS,
    ChangeDataset,
    SamplePlan,
    SampleResult,
    class_counts,
    dataset_yaml_dict,
    make_change_dataset,
    plan_dataset,
    unseen_faults,
)

__all__ = [
    "DEFORMATION_FAULTS",
    "LEAK_FAULTS",
    "SEED_TEST_COUNTS",
    "SEED_TRAIN_COUNTS",
    "ChangeDataset",
    "SamplePlan",
    "SampleResult",
    "class_counts",
    "dataset_yaml_dict",
    "make_change_dataset",
    "plan_dataset",
    "unseen_faults",
]
