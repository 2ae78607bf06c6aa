"""Moved to :mod:`anomap.jobs.map` (``anomap map`` is a job, not a stage); this re-export shim
goes in the next release: import from ``anomap.jobs.map``."""

from __future__ import annotations

from anomap.jobs.map import *  # noqa: F403
from anomap.jobs.map import (
    OUTPUT_FILES,
    MappingProgress,
    MappingResult,
    SensorTrack,
    choose_pose_source,
    config_from_options,
    run_map,
    run_mapping,
)

__all__ = [
    "OUTPUT_FILES",
    "MappingProgress",
    "MappingResult",
    "SensorTrack",
    "choose_pose_source",
    "config_from_options",
    "run_map",
    "run_mapping",
]
