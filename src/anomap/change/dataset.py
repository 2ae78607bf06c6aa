"""Moved to anomap.change.study.dataset; this shim goes in the next release."""

from anomap.change.study.dataset import *  # noqa: F403
from anomap.change.study.dataset import (
    Dataset,
    DatasetFile,
    Labels,
    Sample,
    SampleEntry,
    Split,
    load_dataset,
)
from anomap.inputs import first_repeat  # moved to anomap.inputs

__all__ = [
    "Dataset",
    "DatasetFile",
    "Labels",
    "Sample",
    "SampleEntry",
    "Split",
    "first_repeat",
    "load_dataset",
]
