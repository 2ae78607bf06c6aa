"""Moved to anomap.change.study.evaluate; this shim goes in the next release."""

from anomap.change.study.evaluate import *  # noqa: F403
from anomap.change.study.evaluate import (
    SEED_TABLES,
    Confusion,
    VariantResult,
    evaluate_dataset,
    evaluate_variants,
    load_change_config,
    tables,
    train_dataset_models,
)

__all__ = [
    "SEED_TABLES",
    "Confusion",
    "VariantResult",
    "evaluate_dataset",
    "evaluate_variants",
    "load_change_config",
    "tables",
    "train_dataset_models",
]
