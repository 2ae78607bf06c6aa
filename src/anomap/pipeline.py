"""Moved to :mod:`anomap.jobs.inspect` (``anomap inspect`` is a job); this re-export shim goes
in the next release: import from ``anomap.jobs.inspect``."""

from __future__ import annotations

from anomap.jobs.inspect import *  # noqa: F403
from anomap.jobs.inspect import (
    DEFECT_LABELING,
    INSPECT_ACOUSTIC_LABELING,
    INSPECT_LABELING,
    OPTIONAL_OUTPUT_FILES,
    OUTPUT_FILES,
    DefectsConfig,
    Frame,
    InspectConfig,
    InspectionResult,
    InspectProgress,
    Labels,
    ReportConfig,
    run_inspect,
    run_inspection,
)

__all__ = [
    "DEFECT_LABELING",
    "INSPECT_ACOUSTIC_LABELING",
    "INSPECT_LABELING",
    "OPTIONAL_OUTPUT_FILES",
    "OUTPUT_FILES",
    "DefectsConfig",
    "Frame",
    "InspectConfig",
    "InspectProgress",
    "InspectionResult",
    "Labels",
    "ReportConfig",
    "run_inspect",
    "run_inspection",
]
